"""Tests of the .tir reader/writer and the coefficient validation."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import pytest

from suspension_analysis.errors import SuspensionAnalysisError
from suspension_analysis.tyre.errors import TirError, TirWarning
from suspension_analysis.tyre.params import load_parameters, parameters_from_tir
from suspension_analysis.tyre.tir import format_tir, parse_tir, read_tir, write_tir

MINIMAL = """[MDI_HEADER]
FILE_TYPE = 'tir'
[UNITS]
LENGTH = 'meter'
[MODEL]
FITTYP = 61 $ version
LONGVL = 16.7
[DIMENSION]
UNLOADED_RADIUS = 0.33
[OPERATING_CONDITIONS]
NOMPRES = 1.8D+05
[VERTICAL]
FNOMIN = 4000
VERTICAL_STIFFNESS = 2e5
[LONGITUDINAL_COEFFICIENTS]
PCX1 = 1.6
PDX1 = 1.5
PKX1 = 30
[LATERAL_COEFFICIENTS]
PCY1 = 1.4
PDY1 = 1.6
PKY1 = -25
PKY2 = 1.5
[EXTRA]
BREFF =
[SHAPE]
{radial width}
 1.0    0.0
 1.0    0.4
"""


def test_reads_reference_file_and_values(shared_data: Callable[..., Path]) -> None:
    path = shared_data("tyre", "MagicFormula61_Parameters.tir")
    tir = read_tir(path)
    assert tir.get("FITTYP") == 61.0
    assert tir.get("TYRESIDE") == "RIGHT"
    assert tir.get("PKY1") == -28.3155
    assert tir.find("PKY1") is not None and tir.find("PKY1").line > 0  # type: ignore[union-attr]
    p = load_parameters(path)
    assert p["FNOMIN"] == 6752.0 and p["LMUY"] == 1.0 and p["ALPMAX"] == 0.96


def test_round_trip_reference(tmp_path: Path, shared_data: Callable[..., Path]) -> None:
    path = shared_data("tyre", "MagicFormula61_Parameters.tir")
    tir = read_tir(path)
    out = tmp_path / "copy.tir"
    write_tir(tir, out)
    again = read_tir(out)
    assert again == tir
    assert load_parameters(out).values == load_parameters(path).values


def test_minimal_file_defaults_blank_and_table() -> None:
    tir = parse_tir(MINIMAL)
    assert tir.get("NOMPRES") == 1.8e5  # Fortran exponent
    assert tir.find("BREFF").value is None  # type: ignore[union-attr]
    assert tir.section("SHAPE").raw_lines == ["{radial width}", "1.0    0.0", "1.0    0.4"]  # type: ignore
    with pytest.warns(TirWarning, match="BREFF"):
        p = parameters_from_tir(tir)
    assert math.isnan(p["BREFF"]) and p.blank == ("BREFF",)  # blank -> not given
    # absent -> MFeval readTIR's built-in value (INFLPRES 220 kPa whatever NOMPRES is)
    assert p["LMUX"] == 1.0 and p["INFLPRES"] == 2.2e5 and p["VXLOW"] == 1.0 and p["QSY1"] == 0.01
    assert p["ALPMAX"] == 1.5 and p["FZMIN"] == 100.0 and p["FZMAX"] == 10000.0 and p["PHX1"] == 0.0
    assert parse_tir(format_tir(tir)) == tir
    assert p.replace(LMUY=0.6)["LMUY"] == 0.6
    assert p.replace(BREFF=8.0).blank == ()
    assert p.to_tir().find("BREFF").value is None  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("old", "new", "key", "line"),
    [
        ("FITTYP = 61 $ version", "FITTYP = 72", "FITTYP", 6),
        ("FITTYP = 61 $ version", "FITTYP = 52", "FITTYP", 6),
        ("FITTYP = 61 $ version", "FITTYP = 5", "FITTYP", 6),
        ("PDX1 = 1.5", "PDX1 = one", "PDX1", 17),
        ("PCX1 = 1.6", "PCX1 = 'x'", "PCX1", 16),
        ("FNOMIN = 4000", "FNOMIN =", "FNOMIN", 13),
        ("LENGTH = 'meter'", "LENGTH = 'mm'", "LENGTH", 4),
        ("FNOMIN = 4000", "FNOMIN = -4000", "FNOMIN", 13),
    ],
)
def test_bad_files_name_key_and_line(old: str, new: str, key: str, line: int) -> None:
    with pytest.raises(TirError) as info:
        parameters_from_tir(parse_tir(MINIMAL.replace(old, new)))
    assert info.value.key == key
    assert info.value.line == line
    assert key in str(info.value) and f"line {line}" in str(info.value)
    assert isinstance(info.value, SuspensionAnalysisError)


def test_missing_mandatory_key() -> None:
    with pytest.raises(TirError, match="FITTYP"):
        parameters_from_tir(parse_tir(MINIMAL.replace("FITTYP = 61 $ version\n", "")))


def test_garbage_lines() -> None:
    with pytest.raises(TirError, match="line 2"):
        parse_tir("[MODEL]\nthis is not a tir line\n")
    with pytest.raises(TirError, match="SECTION"):
        parse_tir("FITTYP = 61\n")
    with pytest.raises(TirError, match="cannot read file"):
        read_tir("/nonexistent/x.tir")
