"""Second-order Butterworth low-pass as one ``sos`` section, without importing scipy.signal.

Why not ``scipy.signal.butter``: importing scipy.signal costs ~0.8 s of CPU (it pulls scipy.stats), and the
live chassis node needs only this one 2nd-order design when it starts (a restarted node must publish
within 1 s). test_startup_butter checks both functions against scipy's ``butter(2, fc, fs=fs, output="sos")``
and ``sosfilt_zi`` to 1e-12; the vectorised offline paths keep using scipy.signal itself.
"""

from __future__ import annotations

import math

import numpy as np

from suspension_analysis.chassis._checks import F64
from suspension_analysis.chassis.model_errors import ChassisModelError


def butter2_lowpass_sos(cutoff_hz: float, fs_hz: float) -> F64:
    """(1, 6) section ``[b0, b1, b2, 1, a1, a2]`` of the digital 2nd-order Butterworth low-pass.

    Bilinear transform with pre-warping, as scipy does: ``K = tan(pi fc / fs)``, analog prototype
    ``1 / (s^2 + sqrt(2) s + 1)`` scaled to ``K``; then ``b = K^2 [1, 2, 1] / D``,
    ``a = [1, 2 (K^2 - 1) / D, (1 - sqrt(2) K + K^2) / D]`` with ``D = 1 + sqrt(2) K + K^2``
    (unit gain at DC). ``0 < cutoff_hz < fs_hz / 2`` is the caller's check.
    """
    k = math.tan(math.pi * cutoff_hz / fs_hz)
    k2 = k * k
    d = 1.0 + math.sqrt(2.0) * k + k2
    b0 = k2 / d
    return np.array([[b0, 2.0 * b0, b0, 1.0, 2.0 * (k2 - 1.0) / d, (1.0 - math.sqrt(2.0) * k + k2) / d]])


def sos_step_state(sos: F64) -> F64:
    """(1, 2) direct-form-II-transposed state of one section at rest after a unit step (scipy's
    ``sosfilt_zi`` for a single section): with ``y = sum(b) / sum(a)`` the steady output,
    ``z1 = b2 - a2 y`` and ``z0 = b1 - a1 y + z1`` (the state equations with ``x = 1`` held)."""
    s = np.asarray(sos, dtype=np.float64)
    if s.shape != (1, 6):
        raise ChassisModelError(f"sos_step_state: one section (1, 6) expected, got {s.shape}")
    b0, b1, b2, a0, a1, a2 = (float(c) for c in s[0])
    y = (b0 + b1 + b2) / (a0 + a1 + a2)
    z1 = b2 - a2 * y
    return np.array([[b1 - a1 * y + z1, z1]])
