"""results.csv text: the vectorised formatter and the compiled one give exactly Python's ``%.9g``
text, and the file parses back to the arrays within 9 significant digits (NaN, inf, signs, tiny and
huge values)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.pipeline import RESULTS_COLUMNS
from suspension_analysis.report import outputs
from suspension_analysis.report.csvtext import format_rows
from suspension_analysis.report.errors import ReportError


def reference_text(table: np.ndarray) -> bytes:
    """What ``np.savetxt(fmt="%.9g", delimiter=",")`` wrote: printf ``%.9g`` per value."""
    return "".join(",".join(f"{x:.9g}" for x in row) + "\n" for row in table.tolist()).encode("ascii")


def hostile_table(rows: int = 3000, cols: int = 37, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(rows, cols)) * 10.0 ** rng.integers(-12, 14, size=(rows, cols))
    f = x.ravel()
    specials = [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -2.2250738585072014e-308, 1.7976931348623157e308,
                1e-4, 9.9999999996e-05, 0.000099999999, 999999999.7, 999999999.4, 1e9, 123456789.5, 0.5,
                -1.5, 2.5e-5, 1234.5, 0.00012345, 100.0, 1e8, 99999999.95, 1.0000000005, 0.1, 1 / 3]
    f[: len(specials)] = specials
    f[len(specials) :: 53] = np.round(f[len(specials) :: 53], 2)  # few significant digits
    f[7::41] = rng.integers(-100_000, 100_000, f[7::41].size)  # integers (trailing zeros kept)
    f[11::97] = np.nan
    return x


@pytest.mark.parametrize("compiled", [False, True])
def test_format_rows_is_printf_g9_byte_for_byte(compiled: bool) -> None:
    table = hostile_table()
    assert format_rows(table, compiled) == reference_text(table)


@pytest.mark.parametrize("seed", [3, 4])
def test_compiled_format_equals_numpy_format(seed: int) -> None:
    """The kernels against the numpy path on values near every boundary of the plain notation (powers of
    ten, 9-digit carries, halves of the last digit) and on columns of a results table's kind."""
    rng = np.random.default_rng(seed)
    e = rng.integers(-6, 11, 40_000)
    edge = 10.0 ** e * (1.0 + rng.choice([-1.0, 1.0], e.size) * 10.0 ** -rng.integers(8, 17, e.size))
    half = (rng.integers(10**8, 10**9, e.size) + 0.5) * 10.0 ** (e - 8)
    signed = np.concatenate([edge, half, rng.normal(size=20_000) * 300.0, rng.uniform(0, 7200, 20_000)])
    signed *= rng.choice([-1.0, 1.0], signed.size)
    table = signed[: signed.size // 40 * 40].reshape(-1, 40)
    assert format_rows(table, True) == format_rows(table, False)
    assert format_rows(table[:500], True) == reference_text(table[:500])


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("shape", [(1, 1), (5, 1), (1, 9), (0, 3)])
def test_format_rows_small_shapes(shape: tuple[int, int], compiled: bool) -> None:
    table = np.random.default_rng(1).normal(size=shape) * 1e3
    assert format_rows(table, compiled) == reference_text(table)


def test_format_rows_refuses_a_vector() -> None:
    with pytest.raises(ValueError, match="rows, columns"):
        format_rows(np.zeros(4))


@pytest.mark.parametrize("compiled", [False, True])
def test_write_csv_parses_back_to_the_arrays(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, compiled: bool) -> None:
    monkeypatch.setattr(outputs, "CSV_CHUNK_ROWS", 700)  # several blocks, the last one partial
    monkeypatch.setattr(outputs, "COMPILED_MIN_VALUES", 0 if compiled else 10**12)
    table = hostile_table(2500, len(RESULTS_COLUMNS) + 3, seed=2)
    names = [*RESULTS_COLUMNS, "extra_a", "extra_b", "extra_c"]
    columns = {n: table[:, i] for i, n in enumerate(reversed(names))}  # out of order: contract first
    path = outputs.write_csv(tmp_path / "results.csv", columns)
    with path.open(newline="") as fh:
        header = next(csv.reader(fh))
    assert header == [*RESULTS_COLUMNS, *(c for c in reversed(names) if c not in RESULTS_COLUMNS)]
    back = np.loadtxt(path, delimiter=",", skiprows=1)
    want = np.column_stack([columns[c] for c in header])
    assert back.shape == want.shape
    np.testing.assert_array_equal(np.isnan(back), np.isnan(want))
    np.testing.assert_array_equal(np.signbit(back), np.signbit(want))
    finite = np.isfinite(want)
    np.testing.assert_array_equal(back[~finite & ~np.isnan(want)], want[~finite & ~np.isnan(want)])  # +-inf
    # 9 significant digits: relative error at most half a unit of the 9th digit (plus float rounding)
    # wherever the value is a normal float.
    normal = finite & (np.abs(want) >= 1e-300)
    rel = np.abs(back[normal] - want[normal]) / np.abs(want[normal])
    assert rel.max() <= 5e-9 * (1 + 1e-6)
    assert path.read_bytes().endswith(b"\n")


def test_write_csv_names_missing_contract_columns(tmp_path: Path) -> None:
    with pytest.raises(ReportError, match="lacks contract columns"):
        outputs.write_csv(tmp_path / "r.csv", {"t_s": np.zeros(3)})
