"""Plausibility of the corner loads: lifted wheels, and whether the vehicle file fits the data.

A tyre cannot pull the car down: a negative load estimate means the wheel is off the ground (or the
vehicle file is wrong). :func:`lifted_loads` publishes 0 there and flags the wheel, keeping its σ.
:func:`vehicle_fit_warnings` says when the potentiometer loads and the model disagree beyond their σ over
much of the session, or imply negative loads on more than 1 % of the samples, naming the corner and
the parameter the disagreement points at.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64

CORNER_NAMES = ("front_left", "front_right", "rear_left", "rear_right")
NEGATIVE_FRACTION_MAX = 0.01
"""Share of samples with a negative load beyond which the vehicle file is said not to fit."""
DISAGREE_SIGMA = 2.0
"""Potentiometer and model loads disagree at a sample when they differ by more than this many σ."""
DISAGREE_FRACTION_MAX = 0.3
"""Share of the samples over which a disagreement means the vehicle file does not fit."""


def lifted_loads(fz_n: F64) -> tuple[F64, npt.NDArray[np.bool_]]:
    """Published loads and lifted flags, shaped like ``fz_n`` ((N, 4) or (4,)), N: ``max(Fz, 0)`` (a
    wheel with a negative estimate is lifted: load 0) and ``Fz < 0``. NaN stays NaN, not lifted."""
    lifted = np.asarray(fz_n < 0.0)
    return np.where(lifted, 0.0, fz_n), lifted


def _likely_parameter(diff: F64, model_dyn: F64) -> str:
    """What a potentiometer-minus-model difference points at, from its slope on the model's own
    dynamic load (model minus static): a mean offset is the static loads' (mass, CoG), a slope near -2
    or below -1 the potentiometer's sign, another slope the scale (wheel rate, motion ratio)."""
    ok = np.isfinite(diff) & np.isfinite(model_dyn)
    if ok.sum() < 10:
        return "potentiometer sign or scale, wheel rate, motion ratio or mass"
    x, y = model_dyn[ok], diff[ok]
    var = float(np.var(x))
    slope = float(np.cov(x, y)[0, 1] / var) if var > 0 else 0.0
    if slope < -1.0:
        return "potentiometer sign"
    if abs(slope) > 0.2:
        return f"potentiometer scale, wheel rate or motion ratio (potentiometer swings {1 + slope:.2f} x the model's)"
    return f"mass or CoG position (static corner load; mean difference {float(np.mean(y)):+.0f} N)"


def vehicle_fit_warnings(
    fz_fused_n: F64, model_n: F64, model_std_n: F64, pot_n: F64 | None, pot_std_n: F64 | None, static_fz_n: F64
) -> list[str]:
    """Warnings that the vehicle file does not fit the data, one per corner and reason (empty: fits).

    Args:
        fz_fused_n: (N, 4) fused loads before :func:`lifted_loads`, N. model_n, model_std_n: (N, 4) model
            loads and 1-sigma. pot_n, pot_std_n: (N, 4) potentiometer loads and 1-sigma (None without).
        static_fz_n: (4,) static corner loads, N.
    """
    out: list[str] = []
    for i, name in enumerate(CORNER_NAMES):
        ok = np.isfinite(fz_fused_n[:, i])
        neg = float(np.mean(fz_fused_n[ok, i] < 0.0)) if ok.any() else 0.0
        diff = None if pot_n is None else pot_n[:, i] - model_n[:, i]
        if neg > NEGATIVE_FRACTION_MAX:
            why = (
                "mass, wheel rate, motion ratio or potentiometer scale or sign"
                if diff is None
                else _likely_parameter(diff, model_n[:, i] - static_fz_n[i])
            )
            out.append(
                f"{name}: {100 * neg:.1f} % of samples imply a negative load (down to "
                f"{float(np.nanmin(fz_fused_n[:, i])):.0f} N): the vehicle file does not fit the data "
                f"(likely: {why})"
            )
        if diff is not None and pot_std_n is not None:
            sig = np.sqrt(np.square(model_std_n[:, i]) + np.square(pot_std_n[:, i]))
            both = np.isfinite(diff) & np.isfinite(sig)
            if both.sum() > 0:
                frac = float(np.mean(np.abs(diff[both]) > DISAGREE_SIGMA * sig[both]))
                if frac > DISAGREE_FRACTION_MAX:
                    out.append(
                        f"{name}: potentiometer and model loads differ by more than {DISAGREE_SIGMA:g} sigma on "
                        f"{100 * frac:.0f} % of samples: the vehicle file does not fit the data (likely: "
                        f"{_likely_parameter(diff, model_n[:, i] - static_fz_n[i])})"
                    )
    return out
