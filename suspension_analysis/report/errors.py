"""Errors of the report: bad command-line input and outputs that cannot be written."""

from __future__ import annotations

from suspension_analysis.errors import SuspensionAnalysisError


class ReportError(SuspensionAnalysisError):
    """Bad report input (an argument, an unusable session) or an output that cannot be written."""
