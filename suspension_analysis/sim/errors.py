"""Errors raised by the simulator on bad input."""

from suspension_analysis.errors import SuspensionAnalysisError


class SimError(SuspensionAnalysisError):
    """A simulator parameter or command-line argument is invalid (the message says which and why)."""
