"""Base error type of the project; every subpackage's ``errors.py`` derives from it."""


class SuspensionAnalysisError(Exception):
    """Base of every error this project raises on bad input."""
