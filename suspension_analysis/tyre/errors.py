"""Errors raised by the tyre subpackage on bad input (one place, as the house rules ask)."""

from __future__ import annotations

from suspension_analysis.errors import SuspensionAnalysisError


class TyreError(SuspensionAnalysisError):
    """Base of every error the tyre subpackage raises."""


class TirError(TyreError):
    """A ``.tir`` property file is unreadable, incomplete or of an unsupported format.

    ``key`` and ``line`` (1-based line number in the file, when known) name the culprit; both are
    also written into the message.
    """

    def __init__(
        self, message: str, *, key: str | None = None, line: int | None = None, path: str | None = None
    ) -> None:
        where = []
        if path is not None:
            where.append(str(path))
        if line is not None:
            where.append(f"line {line}")
        if key is not None:
            where.append(f"key {key}")
        text = f"{', '.join(where)}: {message}" if where else message
        super().__init__(text)
        self.key = key
        self.line = line
        self.path = path


class TirWarning(UserWarning):
    """A ``.tir`` file is usable but incomplete: it names the blank keys whose outputs will be NaN."""


class TyreInputError(TyreError):
    """Inputs to a tyre-model call are malformed (shape, dtype, mode number, ...)."""
