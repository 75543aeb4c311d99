"""Errors raised by the chassis subpackage on bad input."""

from suspension_analysis.errors import SuspensionAnalysisError


class VehicleFileError(SuspensionAnalysisError):
    """The vehicle file is missing, unreadable, or a key is absent, of the wrong type or out of range.

    The message names the file, the dotted key (for example ``mass.total_kg``) and the problem.
    """
