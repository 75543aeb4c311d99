"""Errors raised by bag reading and writing. Each names the file and the problem in its message."""

from __future__ import annotations

from pathlib import Path

from suspension_analysis.errors import SuspensionAnalysisError


class BagError(SuspensionAnalysisError):
    """Base of every bag problem; ``path`` is the file or folder concerned."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class BagNotFoundError(BagError):
    """The path does not exist."""


class BagMetadataError(BagError):
    """A rosbag2 folder without a readable ``metadata.yaml``, or metadata naming missing files."""


class BagFormatError(BagError):
    """The file is not an MCAP or rosbag2 sqlite3 file (random bytes, wrong magic, broken records)."""


class BagTruncatedError(BagError):
    """The file ends inside a record (raised only when reading with ``strict=True``).

    Without ``strict`` the reader keeps every message before the damage and records a warning.
    """


class EmptyBagError(BagError):
    """The bag holds no messages (or none on the topics asked for).

    ``available``: every topic the bag's files name, to its message type (for a message that says what
    the bag has instead of the topics asked for).
    """

    def __init__(self, path: str | Path, problem: str, available: dict[str, str] | None = None) -> None:
        self.available = dict(available or {})
        super().__init__(path, problem)


class TopicTypeError(BagError):
    """A topic carries a message type other than the one the contract gives it."""


class MissingTopicError(BagError):
    """A topic the contract requires is not in the bag."""


class MessageDecodeError(BagError):
    """A message could not be decoded with its type's definition."""
