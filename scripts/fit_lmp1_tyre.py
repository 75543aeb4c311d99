"""Make ``config/lmp1_tyre.tir``: a plausible MF 6.1 racing slick fitted to the LMP1 study's peaks.

The study gives no coefficient file, only peaks read off its plots (its slip signs are the opposite of
ISO-W, so here slip signs are flipped and force/moment signs kept):

=====================  ==================  ===================
quantity (curve 1)     study               ISO-W target
=====================  ==================  ===================
Fx peak                -7587 N @ 0.12      -7587 N @ kappa -0.12
Fy peak (+)            5749 N @ 4.3 deg    5749 N @ alpha -4.3 deg
Fy peak (-)            -4691 N @ 6.4 deg   -4691 N @ alpha +6.4 deg
Mz peak (-)            -110 N m @ 3.2 deg  -110 N m @ alpha -3.2 deg
Mz peak (+)            94 N m @ 2.5 deg    94 N m @ alpha +2.5 deg
=====================  ==================  ===================

Method: a base coefficient set chosen by hand for a 710 mm racing slick (values below, written here, not
taken from any file), nominal load FNOMIN = 4000 N; then scipy ``least_squares`` on the few coefficients
that set the peaks and the slips at the peaks (pure slip, FNOMIN, zero camber, INFLPRES, LONGVL):
PDX1, PKX1 (Fx: peak, slip at peak); PDY1, PVY1, PKY1, PHY1 (Fy: level, asymmetry, width, centre);
QDZ1, QDZ6, QBZ1, QHZ1 (Mz: level, asymmetry, width, centre). Residuals are the relative errors
of each peak value and slip (10 equations, 10 unknowns).

The study's second curve of each plot (-8631 N @ 0.12; 7586 N @ 6.48 deg, -7058 N @ 8.2 deg; Mz -66 / 139
N m @ 2.8 / 3.6 deg) is NOT fitted: it is labelled "combined" for Fx yet larger than the pure curve,
which an MF combined-slip reduction cannot produce, and the load it was taken at is not given.

Run: ``python scripts/fit_lmp1_tyre.py [--out config/lmp1_tyre.tir]`` (re-runnable, deterministic).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from suspension_analysis.tyre import TyreModel  # noqa: E402
from suspension_analysis.tyre.curves import peaks_vs_load  # noqa: E402
from suspension_analysis.tyre.params import KEY_SECTION, parameters_from_tir  # noqa: E402
from suspension_analysis.tyre.tir import TirFile, format_tir  # noqa: E402

DEG = math.pi / 180.0
FNOMIN = 4000.0
TARGETS = {  # name: (value, slip) in ISO-W; slip in - or rad
    "fx_neg": (-7587.0, -0.12),
    "fy_pos": (5749.0, -4.3 * DEG),
    "fy_neg": (-4691.0, 6.4 * DEG),
    "mz_neg": (-110.0, -3.2 * DEG),
    "mz_pos": (94.0, 2.5 * DEG),
}
FIT_KEYS = ("PDX1", "PKX1", "PDY1", "PVY1", "PKY1", "PHY1", "QDZ1", "QBZ1", "QDZ6", "QHZ1")

BASE: dict[str, float | str] = {
    "FILE_TYPE": "tir", "FILE_VERSION": 3.0, "FILE_FORMAT": "ASCII",
    "LENGTH": "meter", "FORCE": "newton", "ANGLE": "radians", "MASS": "kg", "TIME": "second",
    "FITTYP": 61.0, "TYRESIDE": "LEFT", "LONGVL": 60.0, "VXLOW": 1.0,
    "UNLOADED_RADIUS": 0.355, "WIDTH": 0.31, "ASPECT_RATIO": 0.3, "RIM_RADIUS": 0.2286, "RIM_WIDTH": 0.33,
    "INFLPRES": 170000.0, "NOMPRES": 170000.0,
    "FNOMIN": FNOMIN, "VERTICAL_STIFFNESS": 300000.0, "VERTICAL_DAMPING": 500.0, "BREFF": 8.0,
    "DREFF": 0.25, "FREFF": 0.07, "Q_RE0": 1.0, "Q_V1": 0.0, "Q_V2": 0.03, "Q_FZ2": 10.0, "Q_FCX": 0.0,
    "Q_FCY": 0.0, "PFZ1": 0.7, "BOTTOM_OFFST": 0.01, "BOTTOM_STIFF": 2000000.0,
    "LONGITUDINAL_STIFFNESS": 400000.0, "LATERAL_STIFFNESS": 160000.0,
    "Q_RA1": 0.55, "Q_RA2": 0.9, "Q_RB1": 1.0, "Q_RB2": -0.5,
    "PRESMIN": 120000.0, "PRESMAX": 220000.0, "FZMIN": 100.0, "FZMAX": 12000.0, "KPUMIN": -0.5,
    "KPUMAX": 0.5, "ALPMIN": -0.4, "ALPMAX": 0.4, "CAMMIN": -0.07, "CAMMAX": 0.07,
    "PCX1": 1.65, "PDX1": 1.9, "PDX2": -0.1, "PEX1": 0.3, "PKX1": 25.0, "PPX3": -0.05, "PPX4": 0.0,
    "RBX1": 13.0, "RBX2": 9.0, "RCX1": 1.0, "REX1": 0.0,
    "PCY1": 1.4, "PDY1": 1.3, "PDY2": -0.12, "PDY3": 0.5, "PEY1": -0.6, "PEY3": 0.0, "PKY1": -30.0,
    "PKY2": 2.0, "PKY4": 2.0, "PKY6": -0.8, "PVY1": 0.0, "PPY3": -0.05,
    "RBY1": 10.0, "RBY2": 8.0, "RCY1": 1.0, "REY1": 0.0,
    "QSX1": 0.0, "QSY1": 0.01, "QSY3": 0.0, "QSY7": 0.85, "QSY8": -0.4,
    "QBZ1": 10.0, "QBZ2": -1.0, "QCZ1": 1.2, "QDZ1": 0.1, "QDZ2": -0.005, "QDZ6": 0.0, "QEZ1": -1.5,
    "QHZ1": 0.0, "PHY1": 0.0, "QBZ10": 0.0, "QBZ9": 10.0,
}


def make_tir(values: dict[str, float | str]) -> TirFile:
    tir = TirFile()
    header = {"FILE_TYPE", "FILE_VERSION", "FILE_FORMAT"}
    units = {"LENGTH", "FORCE", "ANGLE", "MASS", "TIME"}
    for key, value in values.items():
        section = KEY_SECTION.get(key, "MODEL")
        section = "MDI_HEADER" if key in header else "UNITS" if key in units else section
        tir.set(key, value, section)
    return tir


def measure(model: TyreModel) -> dict[str, tuple[float, float]]:
    """The five peaks (value, slip) at FNOMIN, pure slip, as the study would read them."""
    t = peaks_vs_load(model, np.array([FNOMIN]))
    a = np.linspace(-0.15, 0.15, 6001)
    mz = model.steady_state(FNOMIN, 0.0, a).mz_nm
    i_neg = int(np.argmin(np.where(a < 0, mz, np.inf)))
    i_pos = int(np.argmax(np.where(a > 0, mz, -np.inf)))

    def vertex(i: int) -> tuple[float, float]:
        # parabola through the grid extremum and its neighbours: a smooth peak for the fit's Jacobian
        y0, y1, y2 = mz[i - 1], mz[i], mz[i + 1]
        h = a[1] - a[0]
        d = y0 - 2 * y1 + y2
        off = 0.5 * (y0 - y2) / d if d != 0 else 0.0
        return float(y1 - 0.25 * (y0 - y2) * off), float(a[i] + off * h)

    return {
        "fx_neg": (float(t.fx_peak_neg_n[0]), float(t.kappa_at_fx_peak_neg[0])),
        "fy_pos": (float(t.fy_peak_pos_n[0]), float(t.alpha_at_fy_peak_pos_rad[0])),
        "fy_neg": (float(t.fy_peak_neg_n[0]), float(t.alpha_at_fy_peak_neg_rad[0])),
        "mz_neg": vertex(i_neg),
        "mz_pos": vertex(i_pos),
    }


def model_of(x: np.ndarray) -> TyreModel:
    values = dict(BASE)
    values.update(dict(zip(FIT_KEYS, map(float, x), strict=True)))
    return TyreModel(parameters_from_tir(make_tir(values)))


def residuals(x: np.ndarray) -> np.ndarray:
    got = measure(model_of(x))
    res = []
    for name, (value, slip) in TARGETS.items():
        g_value, g_slip = got[name]
        res += [g_value / value - 1.0, g_slip / slip - 1.0]
    return np.array(res)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "config" / "lmp1_tyre.tir"))
    args = ap.parse_args()
    x0 = np.array([float(BASE[k]) for k in FIT_KEYS])
    sol = least_squares(residuals, x0, diff_step=1e-3, x_scale=np.maximum(np.abs(x0), 0.01), max_nfev=400)
    model = model_of(sol.x)
    got = measure(model)
    print("coefficient fit:", ", ".join(f"{k} = {v:.6g}" for k, v in zip(FIT_KEYS, sol.x, strict=True)))
    for name, (value, slip) in TARGETS.items():
        g_value, g_slip = got[name]
        print(f"  {name}: target {value:9.1f} @ {slip:+.4f}   model {g_value:9.1f} @ {g_slip:+.4f}")
    values = dict(BASE)
    values.update(dict(zip(FIT_KEYS, (float(f"{v:.6g}") for v in sol.x), strict=True)))
    text = format_tir(make_tir(values))
    banner = ("$ LMP1 racing slick, MF 6.1. Made by scripts/fit_lmp1_tyre.py: hand-set base coefficients,\n"
              "$ least-squares fit of " + ", ".join(FIT_KEYS) + "\n"
              "$ to the study's pure-slip peaks at FNOMIN (see the script's docstring).\n")
    Path(args.out).write_text(banner + text, encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
