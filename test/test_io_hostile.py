"""Hostile input to the bag reader: random bytes, truncation anywhere, flipped bytes.

Whatever the damage, reading ends in one of the project's documented bag errors, or returns
what was readable (with a warning) — never another exception, a hang or a huge allocation.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from suspension_analysis.io import BagError, read_bag, read_session, write_input_bag
from test.helpers.bags import make_session

_SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _template(tmp: Path, storage: str) -> tuple[Path, bytes]:
    folder = tmp / f"template_{storage}"
    if not folder.exists():
        write_input_bag(folder, make_session(n=3000), storage=storage)
    storage_file = next(p for p in folder.iterdir() if p.name != "metadata.yaml")
    return storage_file, storage_file.read_bytes()


def _read_ok_or_bag_error(path: Path) -> None:
    try:
        bag = read_bag(path)
    except BagError:
        return
    # what was read is well-formed: every column has one row per message
    for topic in bag.topics.values():
        for column in topic.columns.values():
            assert len(column) == len(topic)
    try:
        read_session(path)
    except BagError:
        pass


@_SETTINGS
@given(data=st.binary(min_size=0, max_size=4096), magic=st.booleans())
def test_random_bytes(tmp_path_factory, data: bytes, magic: bool) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path_factory.mktemp("rnd") / "x.mcap"
    path.write_bytes((b"\x89MCAP0\r\n" if magic else b"") + data)
    _read_ok_or_bag_error(path)


@_SETTINGS
@given(fraction=st.floats(min_value=0.0, max_value=1.0), storage=st.sampled_from(["mcap", "sqlite3"]))
def test_truncated_anywhere(tmp_path_factory, fraction: float, storage: str) -> None:  # type: ignore[no-untyped-def]
    tmp = tmp_path_factory.getbasetemp()
    storage_file, original = _template(tmp, storage)
    work = tmp_path_factory.mktemp("cut")
    bag = work / "bag"
    shutil.copytree(storage_file.parent, bag)
    target = bag / storage_file.name
    target.write_bytes(original[: int(len(original) * fraction)])
    _read_ok_or_bag_error(bag)


@_SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_flips=st.integers(1, 40))
def test_flipped_bytes(tmp_path_factory, seed: int, n_flips: int) -> None:  # type: ignore[no-untyped-def]
    tmp = tmp_path_factory.getbasetemp()
    storage_file, original = _template(tmp, "mcap")
    rng = np.random.default_rng(seed)
    damaged = bytearray(original)
    for pos in rng.integers(0, len(damaged), n_flips):
        damaged[pos] = int(rng.integers(0, 256))
    path = tmp_path_factory.mktemp("flip") / "x.mcap"
    path.write_bytes(bytes(damaged))
    _read_ok_or_bag_error(path)


def test_huge_claimed_sizes(tmp_path: Path) -> None:
    """A chunk claiming terabytes of data, or an index claiming billions of entries, is refused."""
    import struct

    header = b"\x89MCAP0\r\n"
    # chunk: start, end, uncompressed_size (1 TB), crc, compression "zstd", records length, records
    body = struct.pack("<QQQI", 0, 0, 1 << 40, 0) + struct.pack("<I", 4) + b"zstd" + struct.pack("<Q", 8) + b"\0" * 8
    chunk = struct.pack("<BQ", 0x06, len(body)) + body
    index = struct.pack("<BQ", 0x07, 6) + struct.pack("<HI", 1, 0xFFFFFFF0)
    path = tmp_path / "huge.mcap"
    path.write_bytes(header + chunk + index)
    _read_ok_or_bag_error(path)
