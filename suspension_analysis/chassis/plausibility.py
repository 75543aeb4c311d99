"""Plausibility of the corner loads: lifted wheels, and whether the vehicle file fits the data.

A tyre cannot pull the car down: a negative load estimate means the wheel is off the ground (or the
vehicle file is wrong). :func:`lifted_loads` publishes 0 there and flags the wheel, keeping its σ.
:func:`vehicle_fit_warnings` says when the potentiometer loads and the model disagree beyond their σ over
much of the session, or imply negative loads on more than 1 % of the samples, naming the corner and
the parameter the disagreement points at.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from suspension_analysis.chassis import _dual
from suspension_analysis.chassis._checks import F64

CORNER_NAMES = ("front_left", "front_right", "rear_left", "rear_right")
NEGATIVE_FRACTION_MAX = 0.01
"""Share of samples with a negative load beyond which the vehicle file is said not to fit."""
DISAGREE_SIGMA = 2.0
"""Potentiometer and model loads disagree at a sample when they differ by more than this many σ."""
DISAGREE_FRACTION_MAX = 0.3
"""Share of the samples over which a disagreement means the vehicle file does not fit."""


def lifted_loads(fz_n: Any) -> tuple[Any, Any]:
    """Published loads and lifted flags, shaped like ``fz_n`` ((N, 4) or (4,) arrays, or one corner's
    float and bool: the live per-sample path), N: ``max(Fz, 0)`` (a wheel with a negative estimate is
    lifted: load 0) and ``Fz < 0``. NaN stays NaN, not lifted."""
    lifted = fz_n < 0.0
    return _dual.where(lifted, 0.0, fz_n), lifted


def likely_parameter(n: float, sx: float, sy: float, sxx: float, sxy: float) -> str:
    """What a potentiometer-minus-model difference ``y`` points at, from its least-squares slope on the
    model's own dynamic load ``x`` (model minus static), given the sums over ``n`` samples: a mean offset
    is the static loads' (mass, CoG), a slope below -1 the potentiometer's sign (it swings against the
    model), another slope beyond 0.2 its scale (wheel rate, motion ratio)."""
    if n < 10:
        return "potentiometer sign or scale, wheel rate, motion ratio or mass"
    var = sxx / n - (sx / n) ** 2
    slope = (sxy / n - sx * sy / n**2) / var if var > 0 else 0.0
    if slope < -1.0:
        return "potentiometer sign"
    if abs(slope) > 0.2:
        return f"potentiometer scale, wheel rate or motion ratio (potentiometer swings {1 + slope:.2f} x the model's)"
    return f"mass or CoG position (static corner load; mean difference {sy / n:+.0f} N)"


class FitMonitor:
    """Running sums behind :func:`vehicle_fit_warnings`, per corner: samples, negative fused loads, the
    lowest, samples where potentiometers and model are both known and where they disagree beyond
    :data:`DISAGREE_SIGMA` σ, and the sums of the difference's regression on the model's dynamic load.
    :meth:`update` takes (M, 4) arrays (the offline session at once, or live chunks); the live per-sample
    path calls it with one row. :meth:`warnings` gives the same text either way."""

    def __init__(self, static_fz_n: F64) -> None:
        self.static = np.asarray(static_fz_n, np.float64)
        self.sums = np.zeros((9, 4))  # n, negative, both, disagree, sx, sy, sxx, sxy, (spare)
        self.lowest = np.full(4, np.inf)
        self.with_pot = False

    def update(
        self, fz_fused_n: F64, model_n: F64, model_std_n: F64, pot_n: F64 | None, pot_std_n: F64 | None
    ) -> None:
        """Add (M, 4) fused loads (before :func:`lifted_loads`), model loads and σ, potentiometer loads
        and σ (None without), N."""
        fz = np.atleast_2d(fz_fused_n)
        ok = np.isfinite(fz)
        s = self.sums
        s[0] += ok.sum(axis=0)
        s[1] += (ok & (fz < 0.0)).sum(axis=0)
        self.lowest = np.minimum(self.lowest, np.where(ok, fz, np.inf).min(axis=0))
        if pot_n is None or pot_std_n is None:
            return
        diff = np.atleast_2d(pot_n) - np.atleast_2d(model_n)
        sig = np.sqrt(np.square(np.atleast_2d(model_std_n)) + np.square(np.atleast_2d(pot_std_n)))
        both = np.isfinite(diff) & np.isfinite(sig)
        self.with_pot = self.with_pot or bool(both.any())
        d = np.where(both, diff, 0.0)
        x = np.where(both, np.atleast_2d(model_n) - self.static, 0.0)
        s[2] += both.sum(axis=0)
        s[3] += (both & (np.abs(d) > DISAGREE_SIGMA * np.where(both, sig, 0.0))).sum(axis=0)
        s[4] += x.sum(axis=0)
        s[5] += d.sum(axis=0)
        s[6] += (x * x).sum(axis=0)
        s[7] += (x * d).sum(axis=0)

    def warnings(self) -> list[str]:
        """The vehicle-file warnings so far, one per corner and reason (empty: the file fits)."""
        out: list[str] = []
        for i, name in enumerate(CORNER_NAMES):
            n, neg, both, dis, sx, sy, sxx, sxy, _ = (float(v) for v in self.sums[:, i])
            why = (
                likely_parameter(both, sx, sy, sxx, sxy)
                if self.with_pot
                else "mass, wheel rate, motion ratio or potentiometer scale or sign"
            )
            if n > 0 and neg / n > NEGATIVE_FRACTION_MAX:
                out.append(
                    f"{name}: {100 * neg / n:.1f} % of samples imply a negative load (down to "
                    f"{self.lowest[i]:.0f} N): the vehicle file does not fit the data (likely: {why})"
                )
            if both > 0 and dis / both > DISAGREE_FRACTION_MAX:
                out.append(
                    f"{name}: potentiometer and model loads differ by more than {DISAGREE_SIGMA:g} sigma on "
                    f"{100 * dis / both:.0f} % of samples: the vehicle file does not fit the data (likely: {why})"
                )
        return out


def vehicle_fit_warnings(
    fz_fused_n: F64, model_n: F64, model_std_n: F64, pot_n: F64 | None, pot_std_n: F64 | None, static_fz_n: F64
) -> list[str]:
    """Warnings that the vehicle file does not fit the data, one per corner and reason (empty: fits):
    :class:`FitMonitor` over a whole session.

    Args:
        fz_fused_n: (N, 4) fused loads before :func:`lifted_loads`, N. model_n, model_std_n: (N, 4) model
            loads and 1-sigma. pot_n, pot_std_n: (N, 4) potentiometer loads and 1-sigma (None without).
        static_fz_n: (4,) static corner loads, N.
    """
    monitor = FitMonitor(static_fz_n)
    monitor.update(fz_fused_n, model_n, model_std_n, pot_n, pot_std_n)
    return monitor.warnings()
