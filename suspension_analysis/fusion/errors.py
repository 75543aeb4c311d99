"""Errors raised by the fusion subpackage on bad input."""

from suspension_analysis.errors import SuspensionAnalysisError


class FusionError(SuspensionAnalysisError):
    """Bad input to the IMU/GPS fusion (wrong shapes, too few valid samples, bad configuration)."""
