"""Errors raised by the chassis model on bad input (the vehicle file has its own in ``errors.py``)."""

from suspension_analysis.errors import SuspensionAnalysisError


class ChassisModelError(SuspensionAnalysisError):
    """Bad input to a chassis-model function: wrong shape, non-finite where finite is required, etc."""
