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

Where the asymmetry comes from (why the coefficients below, not others). The study's lateral curve is
asymmetric: +5749 N at 4.3 deg against -4691 N at 6.4 deg. In the Magic Formula the peak VALUE of
pure-slip Fy is +-Dy + SVy on the two sides, so a peak-value asymmetry of 1058 N can only come from a
vertical shift SVy = 529 N (0.13 Fz); the SLIP at the peaks can also differ through the curvature
Ey (it depends on sign(alpha_y)). A first fit put that shift into PVY1 = 0.13 with PHY1 = -1.05 deg:
the tyre then gave 0.7 Fz at zero slip and zero camber and needed -1.25 deg of slip for zero force, so
the simulated car crabbed down every straight. Real tyres have a zero-slip force (ply steer plus
conicity) of a few percent of Fz at most (|PHY1| <~ 0.003 rad, |PVY1| <~ 0.03), so here:

* PHY1 = PVY1 = 0 (and PHX1 = PVX1 = 0): the tyre is symmetric at zero camber, with no ply steer.
* The peak-value asymmetry is CAMBER's: the study's curve is read as that of a right-hand front tyre
  at the car's static camber (config/vehicle_lmp1.yaml: -3.0 deg automotive, top inboard, which is
  ISO-W gamma = -0.05236 rad on the right side). PVY3 (SVy per Fz per rad of camber) carries the
  529 N; PKY6 (camber stiffness) is kept at a racing-slick -0.6, so the camber thrust at zero slip is
  only Fz PKY6 gamma = 0.03 Fz: MF's SHy = (Kyg0 gamma - SVyg)/Kya then re-centres the curve by a
  fraction of a degree, not the 1.05 deg of the first fit. This is the physical reading: negative
  camber raises the peak grip of a tyre towards the car's centre line (why race cars run it) and
  lowers it the other way. Because the left tyres get the mirrored ISO-W camber, the car as a whole
  stays symmetric (same grip in left and right turns, no net side force on a straight), which a
  camber-independent asymmetry (PVY1, PEY3) would break with one file on both sides.
* The different slips at the peaks come from PEY4 (curvature Ey varying with camber x sign(alpha_y)),
  for the same reason, instead of PEY3 (camber-independent, same on both sides of the car).
* The aligning-moment asymmetry likewise from the camber terms QDZ8 (residual torque with camber)
  and QHZ3 (trail shift with camber), with QDZ6 = QHZ1 = 0 (no torque offset at zero camber).

Cost: PVY3 = -2.53 is about five times the shared MF 6.1 road-tyre file's -0.47 (a low-profile racing
slick is far more camber-sensitive, and the study's curve asks for it); PEY4 = -24.6 is of that file's
order (-20.8) and gives Ey = -1.37 / +0.17 on the two sides at GAMMA_FIT (both below MF's limit of 1);
QDZ8 = -0.12 and QHZ3 = -0.42 are of the order of that file's -0.35 and 0.28. At zero camber the
tyre gives no force at zero slip; at GAMMA_FIT 0.03 Fz (its camber thrust) and zero force at +0.05 deg.

Method: a base coefficient set chosen by hand for a 710 mm racing slick (values below, written here, not
taken from any file), nominal load FNOMIN = 4000 N; then scipy ``least_squares`` on the few coefficients
that set the peaks and the slips at the peaks (pure slip, FNOMIN, gamma = GAMMA_FIT, INFLPRES, LONGVL):
PDX1, PKX1 (Fx: peak, slip at peak); PDY1, PKY1, PVY3, PEY4 (Fy: level, width, camber shift, camber
curvature asymmetry); QDZ1, QBZ1, QDZ8, QHZ3 (Mz: level, width, camber residual torque, camber trail
shift). Residuals are the relative errors of each peak value and slip (10 equations, 10 unknowns).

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
import yaml
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from suspension_analysis.chassis.model import ISO_CAMBER_SIGN  # noqa: E402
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
FIT_KEYS = ("PDX1", "PKX1", "PDY1", "PKY1", "PVY3", "PEY4", "QDZ1", "QBZ1", "QDZ8", "QHZ3")
VEHICLE = Path(__file__).resolve().parents[1] / "config" / "vehicle_lmp1.yaml"


def static_camber_front_right() -> float:
    """ISO-W inclination (rad) of the right front tyre at the vehicle file's static camber: automotive
    camber (negative = top inboard) times ISO_CAMBER_SIGN (+1 on the right: top towards -y positive)."""
    doc = yaml.safe_load(VEHICLE.read_text(encoding="utf-8"))
    return float(ISO_CAMBER_SIGN[1]) * float(doc["suspension"]["static_camber_rad"]["front"])


GAMMA_FIT = static_camber_front_right()  # -0.05236 rad: the camber the study's curves are read at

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
    "PCY1": 1.4, "PDY1": 1.3, "PDY2": -0.12, "PDY3": 0.5, "PEY1": -0.6, "PEY3": 0.0, "PEY4": -20.0,
    "PKY1": -30.0, "PKY2": 2.0, "PKY4": 2.0, "PKY6": -0.6, "PVY1": 0.0, "PVY3": -2.5, "PPY3": -0.05,
    "RBY1": 10.0, "RBY2": 8.0, "RCY1": 1.0, "REY1": 0.0,
    "QSX1": 0.0, "QSY1": 0.01, "QSY3": 0.0, "QSY7": 0.85, "QSY8": -0.4,
    "QBZ1": 10.0, "QBZ2": -1.0, "QCZ1": 1.2, "QDZ1": 0.1, "QDZ2": -0.005, "QDZ6": 0.0, "QEZ1": -1.5,
    "QHZ1": 0.0, "QDZ8": 0.0, "QHZ3": 0.0, "PHY1": 0.0, "QBZ10": 0.0, "QBZ9": 10.0,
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
    """The five peaks (value, slip) at FNOMIN and GAMMA_FIT, pure slip, as the study would read them."""
    t = peaks_vs_load(model, np.array([FNOMIN]), GAMMA_FIT)
    a = np.linspace(-0.15, 0.15, 6001)
    mz = model.steady_state(FNOMIN, 0.0, a, GAMMA_FIT).mz_nm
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


def zero_slip(model: TyreModel, gamma: float) -> tuple[float, float]:
    """Fy (N) at zero slip and the slip angle (rad) of zero Fy, at FNOMIN and camber ``gamma``."""
    fy0 = float(model.steady_state(FNOMIN, 0.0, 0.0, gamma).fy_n)
    a = np.linspace(-0.02, 0.02, 4001)
    fy = model.steady_state(FNOMIN, 0.0, a, gamma).fy_n
    return fy0, float(np.interp(0.0, -fy, a))  # Fy falls with alpha (ISO-W) near zero slip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "config" / "lmp1_tyre.tir"))
    args = ap.parse_args()
    x0 = np.array([float(BASE[k]) for k in FIT_KEYS])
    sol = least_squares(residuals, x0, diff_step=1e-3, x_scale=np.maximum(np.abs(x0), 0.01), max_nfev=400)
    values = dict(BASE)
    values.update(dict(zip(FIT_KEYS, (float(f"{v:.6g}") for v in sol.x), strict=True)))
    model = TyreModel(parameters_from_tir(make_tir(values)))  # the rounded values, as written
    got = measure(model)
    print(f"fit at Fz = {FNOMIN:.0f} N, gamma = {GAMMA_FIT:+.5f} rad; cost {sol.cost:.3g}, {sol.nfev} evaluations")
    print("coefficient fit:", ", ".join(f"{k} = {values[k]:.6g}" for k in FIT_KEYS))
    for name, (value, slip) in TARGETS.items():
        g_value, g_slip = got[name]
        print(f"  {name}: target {value:9.1f} @ {slip:+.4f}   model {g_value:9.1f} @ {g_slip:+.4f}")
    lines = []
    for gamma in (0.0, GAMMA_FIT):
        fy0, a0 = zero_slip(model, gamma)
        lines.append(f"gamma {gamma:+.5f} rad: Fy(0) = {fy0:+.0f} N ({fy0 / FNOMIN:+.3f} Fz), "
                     f"Fy = 0 at alpha = {math.degrees(a0):+.3f} deg")
        print("  zero slip, " + lines[-1])
    text = format_tir(make_tir(values))
    banner = ("$ LMP1 racing slick, MF 6.1. Made by scripts/fit_lmp1_tyre.py: hand-set base coefficients,\n"
              "$ least-squares fit of " + ", ".join(FIT_KEYS) + "\n"
              f"$ to the study's pure-slip peaks at FNOMIN and gamma = {GAMMA_FIT:+.5f} rad (ISO-W): the right\n"
              "$ front tyre at the vehicle file's -3 deg static camber. PHY1 = PVY1 = 0 (no ply steer or\n"
              "$ conicity shift): the study's asymmetric lateral peaks come from camber, PVY3 (peak values)\n"
              "$ and PEY4 (slips at the peaks), and the aligning-moment asymmetry from QDZ8 / QHZ3, so the\n"
              "$ tyre is symmetric at zero camber and mirrored left/right on the car (see the script).\n"
              + "".join(f"$ zero slip at FNOMIN, {line}\n" for line in lines))
    Path(args.out).write_text(banner + text, encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
