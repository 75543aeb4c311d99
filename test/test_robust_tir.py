"""Hostile input to the ``.tir`` reader: random text and bytes, truncation, hostile values, wrong types.

Whatever the file holds, reading it and turning it into a tyre model ends either in a model whose
coefficients are all finite (validity ranges may be open, ±inf; keys left blank are NaN, not given) and
whose forces are finite, or in the tyre subpackage's documented
:class:`~suspension_analysis.tyre.errors.TyreError` — never another exception.
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from suspension_analysis.tyre.errors import TirError, TirWarning, TyreError
from suspension_analysis.tyre.model import TyreModel, load_tir
from suspension_analysis.tyre.params import KEY_SECTION, MANDATORY, parameters_from_tir
from suspension_analysis.tyre.tir import parse_tir, read_tir

ROOT = Path(__file__).resolve().parents[1]
LMP1_TIR = ROOT / "config" / "lmp1_tyre.tir"
LMP1_TEXT = LMP1_TIR.read_text(encoding="utf-8")
_SETTINGS = settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
_OPEN_RANGE_KEYS = {"PRESMIN", "PRESMAX", "FZMAX", "KPUMIN", "KPUMAX", "ALPMIN", "ALPMAX", "CAMMIN", "CAMMAX"}


def _model_or_tyre_error(text: str) -> TyreModel | None:
    """Parse ``text`` into a model; None when refused with a TyreError. Any other exception fails."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TirWarning)
            model = TyreModel.from_tir(parse_tir(text, path="hostile.tir"))
    except TyreError:
        return None
    for key, value in model.params.values.items():
        if key in model.params.blank:
            assert math.isnan(value), f"blank {key} = {value}"
        elif key in KEY_SECTION and key not in _OPEN_RANGE_KEYS:
            assert math.isfinite(value), f"{key} = {value} accepted"
    fz = model.fz_nominal_n
    fx, fy = model.fx_fy(fz, 0.05, 0.05, 0.01, vx=16.7, p=model.params["NOMPRES"])
    assert math.isfinite(float(fx)) and math.isfinite(float(fy)), "a blank key reached the forces"
    return model


@_SETTINGS
@given(text=st.text(max_size=3000))
def test_random_text(text: str) -> None:
    _model_or_tyre_error(text)


@_SETTINGS
@given(lines=st.lists(st.sampled_from(LMP1_TEXT.splitlines()) | st.text(max_size=80), max_size=200))
def test_shuffled_and_foreign_lines(lines: list[str]) -> None:
    """Real lines in any order mixed with random ones: sections, entries and junk in hostile places."""
    _model_or_tyre_error("\n".join(lines))


@_SETTINGS
@given(fraction=st.floats(0.0, 1.0))
def test_truncated_anywhere(fraction: float) -> None:
    cut = LMP1_TEXT[: int(len(LMP1_TEXT) * fraction)]
    model = _model_or_tyre_error(cut)
    if model is None:
        return
    # accepted only if every mandatory key survived the cut (a cut inside the last digits of a number
    # cannot be told from a shorter valid number, so values are not compared)
    present = set(parse_tir(cut).entries())
    assert set(MANDATORY) <= present


HOSTILE_TOKENS = (
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e999",
    "-1e999",
    "1.0D+400",
    "1e308",
    "-1e308",
    "0",
    "-0",
    "5e-324",
    "'text'",
    "''",
    "",
    "abc",
    "1,5",
    "0x10",
    "--1",
    "'unterminated",
    "1e",
    "∞",
)


@_SETTINGS
@given(
    key=st.sampled_from(sorted(parse_tir(LMP1_TEXT).entries())),
    token=st.sampled_from(HOSTILE_TOKENS)
    | st.floats(allow_nan=True, allow_infinity=True).map(repr)
    | st.text(max_size=20),
)
def test_hostile_value(key: str, token: str) -> None:
    """One entry's value replaced by a hostile token."""
    lines = []
    for line in LMP1_TEXT.splitlines():
        head = line.split("=", 1)[0].strip().upper()
        lines.append(f"{key} = {token}" if "=" in line and head == key else line)
    model = _model_or_tyre_error("\n".join(lines))
    if model is not None and key in MANDATORY:
        assert math.isfinite(model.params[key])


@pytest.mark.parametrize("key", ["FNOMIN", "LFZO", "PCY1", "PDY1", "PKY1", "QSY1", "VXLOW"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_coefficient_is_refused_with_its_key(key: str, value: str) -> None:
    tir = parse_tir(LMP1_TEXT)
    section = "SCALING_COEFFICIENTS" if key.startswith("L") else KEY_SECTION[key]
    tir.set(key, float(value), section=section)
    with pytest.raises(TirError, match=key):
        parameters_from_tir(tir)


def test_open_validity_range_stays_allowed() -> None:
    tir = parse_tir(LMP1_TEXT)
    tir.set("FZMAX", math.inf, section="VERTICAL_FORCE_RANGE")
    tir.set("ALPMIN", -math.inf, section="SLIP_ANGLE_RANGE")
    params = parameters_from_tir(tir)
    assert params["FZMAX"] == math.inf and params["ALPMIN"] == -math.inf


@_SETTINGS
@given(data=st.binary(max_size=4096), prefix=st.booleans())
def test_random_bytes_file(tmp_path_factory: pytest.TempPathFactory, data: bytes, prefix: bool) -> None:
    path = tmp_path_factory.mktemp("tir") / "x.tir"
    path.write_bytes((LMP1_TEXT[:400].encode() if prefix else b"") + data)
    try:
        load_tir(path)
    except TyreError:
        pass


def test_wrong_kind_of_path(tmp_path: Path) -> None:
    with pytest.raises(TirError):
        load_tir(tmp_path)  # a folder
    with pytest.raises(TirError):
        load_tir(tmp_path / "missing.tir")
    (tmp_path / "empty.tir").write_bytes(b"")
    with pytest.raises(TirError):
        read_tir(tmp_path / "empty.tir")


def test_huge_line_is_refused_without_blowup(tmp_path: Path) -> None:
    """A 5 MB line of digits in place of a value: a number (huge → inf) refused by key, no hang."""
    text = re.sub(r"(?m)^FNOMIN\s*=.*$", "FNOMIN = " + "9" * 5_000_000, LMP1_TEXT)
    assert len(text) > 5_000_000
    with pytest.raises(TirError):
        TyreModel.from_tir(parse_tir(text))
