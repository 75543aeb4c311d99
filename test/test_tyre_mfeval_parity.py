"""Parity with MFeval 4.3.1 on files beyond the shared MF 6.1 sample: blank fields, Q_FZ2 = 0, MF 6.2.

Reference tables: ``test/data/mfeval_{blank,mf62}_mode*.csv`` (made by ``scripts/make_mfeval_tables.py``,
see ``test/data/PROVENANCE.md``) and the shared ``mfeval_{PacejkaBook,FSAE}_Defaults_mode*.csv``
(``PROVENANCE_more.md``). Every column but instKya (a row-difference, meaningless for a table) is compared:
the NaN / Inf pattern exactly, finite values to 1e-3 N (N·m) for forces and moments, 1e-6 relative otherwise.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from suspension_analysis.tyre import TirError, TyreModel, mfeval
from suspension_analysis.tyre.compat import MFEVAL_COLUMNS
from suspension_analysis.tyre.errors import TirWarning
from suspension_analysis.tyre.inverse import inverse_combined, inverse_lateral
from suspension_analysis.tyre.mf61 import _fz_62
from suspension_analysis.tyre.tir import parse_tir
from test.helpers.paths import shared_path

DATA = Path(__file__).parent / "data"
SHARED = shared_path("tyre", "MagicFormula61_Parameters.tir").parent
FORCE_COLUMNS = {"Fx", "Fy", "Fz", "Mx", "My", "Mz", "Mzr"}
BLANKED = ("VERTICAL_STIFFNESS", "BREFF", "DREFF", "FREFF", "FZMIN", "FZMAX")


def blank_copy(text: str, keys: tuple[str, ...] = BLANKED) -> str:
    """``text`` with the value of each key removed, comment and line end kept (as the table generator)."""
    for key in keys:
        text, n = re.subn(rf"^({key}\s*=\s*)[^\s$!]+", r"\1", text, flags=re.M)
        assert n == 1, key
    return text


def compare(out: np.ndarray, ref: np.ndarray, skip: frozenset[str] = frozenset()) -> dict[str, int]:
    """Assert ``out`` equals MFeval's ``ref`` column by column (all but ``skip`` and instKya); returns the
    number of rows in which each skipped column differs."""
    assert out.shape == ref.shape
    differ: dict[str, int] = {}
    for j, name in enumerate(MFEVAL_COLUMNS):
        if name == "instKya":
            continue
        o, r = out[:, j], ref[:, j]
        same_special = (np.isnan(o) == np.isnan(r)) & (np.isposinf(o) == np.isposinf(r)) & (
            np.isneginf(o) == np.isneginf(r)
        )
        finite = np.isfinite(r) & np.isfinite(o)
        with np.errstate(invalid="ignore"):
            err = np.abs(o - r)
            if name in FORCE_COLUMNS:
                bad = finite & (err > 1e-3)
            else:
                bad = finite & (err / np.maximum(1.0, np.abs(r)) > 1e-6)
        bad |= ~same_special
        if name in skip:
            differ[name] = int(bad.sum())
            continue
        rows = np.flatnonzero(bad)
        assert rows.size == 0, (
            f"column {name}: {rows.size} rows differ, e.g. row {rows[0]}: {o[rows[0]]!r} vs MFeval {r[rows[0]]!r}"
        )
    return differ


def _table(folder: Path, stem: str) -> tuple[np.ndarray, np.ndarray]:
    inputs = np.loadtxt(folder / f"{stem}_inputs.csv", delimiter=",", skiprows=1)
    ref = np.genfromtxt(folder / f"{stem}.csv", delimiter=",", skip_header=1)
    assert ref.shape == (inputs.shape[0], 30)
    return inputs, ref


# ---------------------------------------------------------------- blank fields


@pytest.fixture(scope="module")
def blank_tir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    src = (SHARED / "MagicFormula61_Parameters.tir").read_bytes().decode("latin-1")
    path = tmp_path_factory.mktemp("blank") / "blank.tir"
    path.write_bytes(blank_copy(src).encode("latin-1"))
    return path


@pytest.fixture(scope="module")
def blank_model(blank_tir: Path) -> TyreModel:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TirWarning)
        return TyreModel.from_tir(blank_tir)


def test_blank_fields_warn_once_naming_them(blank_tir: Path) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = TyreModel.from_tir(blank_tir)
    tir_warnings = [w for w in caught if issubclass(w.category, TirWarning)]
    assert len(tir_warnings) == 1
    text = str(tir_warnings[0].message)
    assert all(key in text for key in BLANKED)
    assert model.params.blank == BLANKED
    assert all(np.isnan(model.params[key]) for key in BLANKED)
    # a blank limit is switched off, not NaN, for the callers of the validity ranges
    assert model.fz_range_n == (-np.inf, np.inf)


@pytest.mark.parametrize("use_mode", [111, 121, 211, 112])
def test_blank_fields_match_mfeval(blank_model: TyreModel, use_mode: int) -> None:
    inputs, ref = _table(DATA, f"mfeval_blank_mode{use_mode}")
    out = mfeval(blank_model, inputs, use_mode)
    compare(out, ref)
    # the pattern the table holds: Re, 2a, 2b NaN; rho 0 and Cz Inf where loaded; forces all finite
    col = {name: j for j, name in enumerate(MFEVAL_COLUMNS)}
    assert np.all(np.isnan(out[:, [col["Re"], col["2a"], col["2b"]]]))
    loaded = inputs[:, 0] > 0
    assert np.all(np.isposinf(out[loaded, col["Cz"]])) and np.all(out[loaded, col["rho"]] == 0.0)
    assert np.all(np.isfinite(out[:, [col[n] for n in ("Fx", "Fy", "Mx", "My", "Mz")]]))


def test_blank_file_inverts_slips(blank_model: TyreModel) -> None:
    """The slip inversion needs only forces: it recovers the slips that made them."""
    rng = np.random.default_rng(3)
    n = 200
    fz = rng.uniform(2000.0, 9000.0, n)
    kappa = rng.uniform(-0.05, 0.05, n)
    alpha = rng.uniform(-0.05, 0.05, n)
    fx, fy = blank_model.fx_fy(fz, kappa, alpha, 0.0)
    res = inverse_combined(blank_model, fx, fy, fz)
    assert not res.saturated.any()
    np.testing.assert_allclose(res.kappa, kappa, atol=1e-8)
    np.testing.assert_allclose(res.alpha_rad, alpha, atol=1e-8)
    _, fy_pure = blank_model.fx_fy(fz, 0.0, alpha, 0.0)
    np.testing.assert_allclose(inverse_lateral(blank_model, fy_pure, fz).slip, alpha, atol=1e-8)


def test_absent_key_takes_mfeval_default(blank_tir: Path) -> None:
    text = blank_tir.read_bytes().decode("latin-1")
    gone = re.sub(r"^(BREFF|FZMAX)\s*=.*$", "", text, flags=re.M)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TirWarning)
        model = TyreModel.from_tir(parse_tir(gone))
    assert model.params["BREFF"] == 8.4 and model.params["FZMAX"] == 10000.0  # readTIR's built-in values
    assert "BREFF" not in model.params.blank


@pytest.mark.parametrize(("key", "force"), [("PDY1", "Fy"), ("PKX1", "Fx"), ("FNOMIN", "Fx and Fy")])
def test_blank_force_coefficient_is_refused_naming_it(blank_tir: Path, key: str, force: str) -> None:
    text = blank_copy(blank_tir.read_bytes().decode("latin-1"), (key,))
    with pytest.raises(TirError, match=f"key {key}: blank, and {force} cannot be computed") as info:
        TyreModel.from_tir(parse_tir(text))
    assert info.value.key == key and info.value.line is not None


# ---------------------------------------------------------------- Q_FZ2 = 0 (MFeval's own example files)

Q_FZ2_ZERO_COLUMNS = frozenset({"rho", "Rl", "Cz"})
"""The columns where the linear deflection law (Q_FZ2 = 0) differs from MFeval, which divides 0/0 there and
reports rho = 0, Rl = R_omega, Cz = Inf (see the shared PROVENANCE_more.md)."""


@pytest.mark.parametrize("name", ["PacejkaBook_Defaults", "FSAE_Defaults"])
@pytest.mark.parametrize("use_mode", [111, 121, 112, 122, 222])
def test_q_fz2_zero_files_match_mfeval_but_the_deflection(name: str, use_mode: int) -> None:
    model = TyreModel.from_tir(SHARED / f"{name}.tir")
    assert model.params["Q_FZ2"] == 0.0
    inputs, ref = _table(SHARED, f"mfeval_{name}_mode{use_mode}")
    out = mfeval(model, inputs, use_mode)
    differ = compare(out, ref, skip=Q_FZ2_ZERO_COLUMNS)
    col = {n: j for j, n in enumerate(MFEVAL_COLUMNS)}
    loaded = out[:, col["Fz"]] > 0
    # MFeval's degenerate reading, and the linear law here: rho = Fz / (Cz0 (1 + PFZ1 dpi) corr), Cz finite
    assert np.all(ref[loaded, col["rho"]] == 0.0) and np.all(np.isposinf(ref[loaded, col["Cz"]]))
    assert np.all(out[loaded, col["rho"]] > 0.0) and np.all(np.isfinite(out[loaded, col["Cz"]]))
    assert np.all(out[:, col["Rl"]] < ref[:, col["Rl"]] + 1e-15)
    assert min(differ["rho"], differ["Cz"]) >= int(loaded.sum())
    if use_mode % 10 == 2:  # QDZ9..11 = 0: MFeval's turn-slip Mz is NaN in every row, and here too
        assert np.all(np.isnan(out[:, col["Mz"]])) and np.all(np.isnan(out[:, col["Mzr"]]))


def test_q_fz2_zero_linear_law_equals_small_q_fz2_limit() -> None:
    """The linear law is the Q_FZ2 -> 0 limit of the quadratic one (the physically right reading)."""
    model = TyreModel.from_tir(SHARED / "PacejkaBook_Defaults.tir")
    x = np.array([[2000.0, 0.02, 0.03, 0.01, 0.0, 20.0, 0.0], [6000.0, -0.05, -0.1, 0.0, 0.0, 30.0, 0.0]])
    rho0 = mfeval(model, x, 111)[:, 13]
    # Q_V2 = Q_FCX = Q_FCY = 0 and P = NOMPRES in this file: Fz = Cz0 rho exactly
    np.testing.assert_allclose(rho0, x[:, 0] / model.params["VERTICAL_STIFFNESS"], rtol=1e-14)
    rho_small = mfeval(model.with_scaling(Q_FZ2=1e-8), x, 111)[:, 13]
    np.testing.assert_allclose(rho0, rho_small, rtol=1e-5)


# ---------------------------------------------------------------- MF 6.2 (FITTYP 62)


@pytest.fixture(scope="module")
def mf62() -> TyreModel:
    return TyreModel.from_tir(DATA / "MagicFormula62_Parameters.tir")


RADIUS_COLUMNS = frozenset({"rho", "Rl", "Cz"})


def _mfeval_secant_converged(model: TyreModel, inputs: np.ndarray, ref: np.ndarray, limits: bool) -> np.ndarray:
    """Rows where MFeval's own loaded radius satisfies the MF 6.2 vertical force law to its tolerance
    (FNOMIN 1e-6), evaluated with MFeval's outputs. Elsewhere its secant stopped unconverged after 18 updates
    (at a few loads below ~6 % of FNOMIN, with Rl beyond R0), and the iterate it returns depends on every
    rounding on the way."""
    k = model.params.values
    r0 = k["UNLOADED_RADIUS"]
    col = {n: j for j, n in enumerate(MFEVAL_COLUMNS)}
    gamma = ref[:, col["gamma"]]
    if limits:
        gamma = np.clip(gamma, k["CAMMIN"], k["CAMMAX"])
    dpi = (ref[:, col["P"]] - k["NOMPRES"]) / k["NOMPRES"]
    omega = ref[:, col["omega"]]
    romega = r0 * (k["Q_RE0"] + k["Q_V1"] * (omega * r0 / k["LONGVL"]) ** 2)
    with np.errstate(all="ignore"):
        fz, _ = _fz_62(k, ref[:, col["Rl"]], ref[:, col["Fx"]], ref[:, col["Fy"]], gamma, omega, romega, dpi)
    return np.abs(fz - np.maximum(inputs[:, 0], 0.0)) <= k["FNOMIN"] * 1e-6


@pytest.mark.parametrize("use_mode", [111, 121, 211, 112])
def test_mf62_matches_mfeval(mf62: TyreModel, use_mode: int) -> None:
    assert mf62.params.fittyp == 62 and mf62.params["Q_CAM1"] == 85.19 and mf62.params["Q_FYS3"] == 88211.7
    inputs, ref = _table(DATA, f"mfeval_mf62_mode{use_mode}")
    out = mfeval(mf62, inputs, use_mode)
    compare(out, ref, skip=RADIUS_COLUMNS)  # every other column, every row
    ok = _mfeval_secant_converged(mf62, inputs, ref, use_mode < 200)
    assert ok.mean() > 0.94
    compare(out[ok], ref[ok])  # the radius columns where MFeval's secant converged


def test_mf62_vertical_terms_change_only_the_radius(mf62: TyreModel) -> None:
    """The MF 6.2 terms move rho, Rl and Cz (and nothing else) away from the MF 6.1 law of the same file."""
    inputs, _ = _table(DATA, "mfeval_mf62_mode111")
    as61 = TyreModel(mf62.params.replace(FITTYP=61.0))
    a, b = mfeval(mf62, inputs, 111), mfeval(as61, inputs, 111)
    col = {n: j for j, n in enumerate(MFEVAL_COLUMNS)}
    moved = [n for n in MFEVAL_COLUMNS if n != "instKya" and not np.allclose(a[:, col[n]], b[:, col[n]], rtol=1e-12)]
    assert moved == ["rho", "Rl", "Cz"]
    camber = np.abs(inputs[:, 3]) > 0.02
    assert np.all(np.abs(a[camber, col["rho"]] - b[camber, col["rho"]]) > 1e-7)


def test_blank_file_drives_the_report_tyre_figures_and_corner_slips(blank_model: TyreModel) -> None:
    """What the report computes from a tyre (corner slips, the tyre figures' curves) needs only forces."""
    from suspension_analysis.chassis.slip import invert_slip
    from suspension_analysis.tyre import curves

    rng = np.random.default_rng(5)
    n = 30
    fz = rng.uniform(2000, 6000, (n, 4))
    kappa = rng.uniform(-0.04, 0.04, (n, 4))
    alpha = rng.uniform(-0.06, 0.06, (n, 4))
    vx = rng.uniform(20, 60, (n, 4))
    p = np.full(4, 2.6e5)
    fx, fy = blank_model.fx_fy(fz, kappa, alpha, 0.0, vx=vx, p=p)
    sigma = np.full((n, 4), 50.0)
    out = invert_slip(blank_model, blank_model, fx, fy, fz, np.zeros((n, 4)), vx, p, sigma, sigma)
    np.testing.assert_allclose(out.slip_ratio, kappa, atol=1e-6)
    np.testing.assert_allclose(out.slip_angle_rad, -alpha, atol=1e-6)  # contract sign = -MF sign
    assert np.all(np.isfinite(out.grip_utilisation)) and np.all(np.isfinite(out.slip_angle_std_rad))
    # The curves the report's tyre figure draws, all finite.
    for sweep in (curves.fx_kappa(blank_model, 4000.0), curves.fy_alpha(blank_model, 4000.0),
                  curves.load_sweep(blank_model)):
        assert np.all(np.isfinite(sweep.fx_n)) and np.all(np.isfinite(sweep.fy_n))
    st = curves.stiffness_vs_load(blank_model)
    assert np.all(np.isfinite(st.cornering_stiffness_n_per_rad)) and np.all(np.isfinite(st.longitudinal_stiffness_n))
    el = curves.friction_ellipse(blank_model, 4000.0)
    assert np.all(np.isfinite(el.fx_n)) and np.all(np.isfinite(el.fy_n)) and np.ptp(el.fy_n) > 0


# ---------------------------------------------------------------- MF 5.2 / PAC2002 (FITTYP 6, 21)


@pytest.fixture(scope="module")
def mf52() -> TyreModel:
    return TyreModel.from_tir(DATA / "MagicFormula52_Parameters.tir")


@pytest.mark.parametrize("use_mode", [111, 121, 211, 112])
def test_mf52_matches_mfeval(mf52: TyreModel, use_mode: int) -> None:
    assert mf52.params.fittyp == 6 and mf52.params["PHY3"] == 0.006973 and mf52.params["PTY2"] == 2.8506
    inputs, ref = _table(DATA, f"mfeval_mf52_mode{use_mode}")
    compare(mfeval(mf52, inputs, use_mode), ref)


def test_mf52_terms_are_the_ones_that_differ_from_mf61(mf52: TyreModel) -> None:
    """Read as MF 6.1, the same file moves exactly the outputs MF 5.2 defines otherwise (SHy's PHY3 camber
    term reaches Fy, Mx, Mz and their dependants; My, 2a, 2b, sigmax, sigmay have their own MF 5.2 forms)."""
    inputs, ref = _table(DATA, "mfeval_mf52_mode111")
    as61 = TyreModel(mf52.params.replace(FITTYP=61.0))
    a, b = mfeval(mf52, inputs, 111), mfeval(as61, inputs, 111)
    col = {n: j for j, n in enumerate(MFEVAL_COLUMNS)}
    for name in ("Fy", "Mz", "My", "2a", "2b", "sigmax", "sigmay"):
        assert not np.allclose(a[:, col[name]], b[:, col[name]], rtol=1e-9), name
    for name in ("Fz", "Kxk", "Kya", "mux", "Cx", "Cy", "Re"):
        np.testing.assert_allclose(a[:, col[name]], b[:, col[name]], rtol=1e-12, err_msg=name)
    # the contact patch width of MF 5.2 is half the section width
    np.testing.assert_allclose(a[:, col["2b"]], mf52.params["WIDTH"])


def test_mfeval_blocks_change_nothing() -> None:
    """Rows of a long table (several evaluation blocks) equal the same rows evaluated alone, bit for bit."""
    from suspension_analysis.tyre import compat

    model = TyreModel.from_tir(SHARED / "MagicFormula61_Parameters.tir")
    rng = np.random.default_rng(8)
    n = 2 * compat._BLOCK + 77
    x = np.column_stack(
        [
            rng.uniform(0, 12000, n),
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(-0.1, 0.1, n),
            rng.uniform(-0.05, 0.05, n),
            rng.uniform(-5, 60, n),
            np.where(rng.random(n) < 0.1, 0.0, rng.uniform(2e5, 3e5, n)),
        ]
    )
    for mode in (111, 212):
        whole = mfeval(model, x, mode)
        for start in (0, compat._BLOCK - 3, n - 40):
            part = mfeval(model, x[start : start + 40], mode)
            np.testing.assert_array_equal(whole[start : start + 40, :28], part[:, :28])
            np.testing.assert_array_equal(whole[start : start + 40, 29], part[:, 29])


@pytest.mark.parametrize("name", ["MagicFormula52_Parameters.tir", "MagicFormula62_Parameters.tir"])
def test_other_versions_invert_and_track_with_the_same_equations(name: str) -> None:
    """The inverse and the per-sample tracker read the version's force terms (MF 5.2's SHy) from the same
    prepared coefficients as the forward model."""
    from suspension_analysis.tyre.tracking import ScalarMF61

    model = TyreModel.from_tir(DATA / name)
    rng = np.random.default_rng(12)
    n = 300
    fz = rng.uniform(0.3, 1.5, n) * model.fz_nominal_n
    kappa = rng.uniform(-0.04, 0.04, n)
    alpha = rng.uniform(-0.05, 0.05, n)
    gamma = rng.uniform(-0.05, 0.05, n)
    fx, fy = model.fx_fy(fz, kappa, alpha, gamma, vx=20.0)
    res = inverse_combined(model, fx, fy, fz, gamma, 20.0)
    assert not res.saturated.any()
    np.testing.assert_allclose(res.kappa, kappa, atol=1e-8)
    np.testing.assert_allclose(res.alpha_rad, alpha, atol=1e-8)
    s = ScalarMF61(model)
    p = model.params["INFLPRES"]
    for i in range(0, n, 10):
        co = s.coefficients(float(fz[i]), float(gamma[i]), 20.0, p)
        assert co is not None
        got = s.forces(co, float(kappa[i]), float(alpha[i]))
        np.testing.assert_allclose(got, (fx[i], fy[i]), rtol=1e-9, atol=1e-6)
    # MF 5.2's SHy camber term is in the forces: read as MF 6.1 the file gives another Fy at camber
    if model.params.fittyp == 6:
        other = TyreModel(model.params.replace(FITTYP=61.0)).fx_fy(fz, kappa, alpha, gamma, vx=20.0)[1]
        assert np.max(np.abs(other - fy)) > 1.0
