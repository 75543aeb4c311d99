"""The per-message stamp rule shared by the offline intake (``io.intake``) and the live stamp buffers
(``nodes.sync``). Plain Python without imports: the live nodes load it at start-up."""

from __future__ import annotations

JUMP_BACK_NS = 1_000_000_000
"""A stamp this much (1 s) older than the newest accepted one is a jump of the clock (a restarted
source, a looped replay), not a late message."""

ACCEPT, REPEATED, LATE, JUMP = "accept", "repeated", "late", "jump"
"""Verdicts of :func:`stamp_verdict`."""


def stamp_verdict(last_ns: int, stamp_ns: int, jump_back_ns: int = JUMP_BACK_NS) -> str:
    """The stamp rule for a stream arriving one message at a time.

    ``last_ns``: newest stamp accepted so far (<= 0: none). Returns :data:`JUMP` for a stamp more than
    ``jump_back_ns`` older (the clock restarted: begin again from it), :data:`REPEATED` for the same
    stamp, :data:`LATE` for an older stamp within ``jump_back_ns`` or a stamp <= 0 (both refused), else
    :data:`ACCEPT`. Offline, ``io.intake.order_stream`` applies the same thresholds to a whole stream
    and sorts late samples in instead of refusing them.
    """
    if stamp_ns <= 0:
        return LATE
    if last_ns > 0 and stamp_ns < last_ns - jump_back_ns:
        return JUMP
    if stamp_ns == last_ns:
        return REPEATED
    if stamp_ns < last_ns:
        return LATE
    return ACCEPT
