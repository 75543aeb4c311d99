"""Idiomatic API of the MF tyre (6.1, 6.2 or 5.2): :class:`TyreModel` with named, broadcasting outputs.

Inputs broadcast against each other (scalars and arrays of any common shape); outputs have the
broadcast shape. Axes ISO-W (see :mod:`suspension_analysis.tyre.mf61`); SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from suspension_analysis.tyre.coefficients import MF61Coefficients
from suspension_analysis.tyre.errors import TyreInputError
from suspension_analysis.tyre.mf61 import ArrayLike, FloatArray, Mode, evaluate
from suspension_analysis.tyre.params import (
    TyreParameters,
    load_parameters,
    parameters_from_tir,
)
from suspension_analysis.tyre.tir import TirFile

DEFAULT_MODE = 111
"""Limit checks on, TNO alpha (no alpha*), no turn slip: the MF-Tyre default and MFeval's example."""

_CHUNK = 16384  # elements per block on the fast path: keeps every temporary in L2 cache


@dataclass(frozen=True)
class TyreOutputs:
    """Steady-state outputs, each an array of the broadcast input shape (ISO-W, SI units)."""

    fx_n: FloatArray
    """Longitudinal force Fx, N."""
    fy_n: FloatArray
    """Lateral force Fy, N."""
    fz_n: FloatArray
    """Normal load as input (negative set to 0), N."""
    mx_nm: FloatArray
    """Overturning moment Mx, N·m."""
    my_nm: FloatArray
    """Rolling resistance moment My, N·m."""
    mz_nm: FloatArray
    """Self-aligning moment Mz, N·m."""
    kappa: FloatArray
    """Slip ratio as used for output (low-speed reduced, not clipped), -."""
    alpha_rad: FloatArray
    """Slip angle as input (0 where Vx = 0), rad."""
    gamma_rad: FloatArray
    """Inclination angle as input, rad."""
    phit_per_m: FloatArray
    """Turn slip as used (phit·cos(alpha) with limit checks), 1/m."""
    vx_mps: FloatArray
    """Forward speed of the contact centre, m/s."""
    p_pa: FloatArray
    """Inflation pressure used (clipped to the file's range with limit checks), Pa."""
    re_m: FloatArray
    """Effective rolling radius, m."""
    rho_m: FloatArray
    """Vertical tyre deflection, m."""
    contact_length_m: FloatArray
    """Contact patch length 2a, m."""
    trail_m: FloatArray
    """Pneumatic trail t, m."""
    mux: FloatArray
    """Longitudinal friction coefficient, -."""
    muy: FloatArray
    """Lateral friction coefficient, -."""
    omega_radps: FloatArray
    """Wheel spin rate (from kappa, Vx and Re), rad/s."""
    rl_m: FloatArray
    """Loaded radius, m."""
    contact_width_m: FloatArray
    """Contact patch width 2b, m."""
    mzr_nm: FloatArray
    """Residual aligning torque Mzr, N·m."""
    cx_npm: FloatArray
    """Overall longitudinal carcass stiffness, N/m."""
    cy_npm: FloatArray
    """Overall lateral carcass stiffness, N/m."""
    cz_npm: FloatArray
    """Vertical stiffness (secant Fz/rho), N/m."""
    kya_nprad: FloatArray
    """Cornering stiffness dFy0/dalpha at zero slip (signed), N/rad."""
    sigmax_m: FloatArray
    """Longitudinal relaxation length, m."""
    sigmay_m: FloatArray
    """Lateral relaxation length, m."""
    kxk_n: FloatArray
    """Longitudinal slip stiffness dFx0/dkappa at zero slip, N (per unit slip)."""


_MFEVAL_NAME = {
    "fx_n": "fx",
    "fy_n": "fy",
    "fz_n": "Fz",
    "mx_nm": "Mx",
    "my_nm": "My",
    "mz_nm": "Mz",
    "kappa": "kappa",
    "alpha_rad": "alpha",
    "gamma_rad": "gamma",
    "phit_per_m": "phit",
    "vx_mps": "Vx",
    "p_pa": "P",
    "re_m": "Re",
    "rho_m": "rho",
    "contact_length_m": "2a",
    "trail_m": "t",
    "mux": "mux",
    "muy": "muy",
    "omega_radps": "omega",
    "rl_m": "Rl",
    "contact_width_m": "2b",
    "mzr_nm": "Mzr",
    "cx_npm": "Cx",
    "cy_npm": "Cy",
    "cz_npm": "Cz",
    "kya_nprad": "Kya",
    "sigmax_m": "sigmax",
    "sigmay_m": "sigmay",
    "kxk_n": "Kxk",
}


def _as_float(name: str, value: ArrayLike) -> FloatArray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise TyreInputError(f"{name} must be real numbers, got dtype {arr.dtype}")
    return arr.astype(np.float64, copy=False)


class TyreModel:
    """An MF 6.1 / 6.2 / 5.2 tyre: coefficients plus the steady-state, fast-path and helper evaluations.

    Build with :meth:`from_tir` (or :func:`load_tir`); ``params.replace(LMUX=..., LMUY=...)`` and
    :meth:`with_scaling` give the same tyre on another surface.
    """

    def __init__(self, params: TyreParameters) -> None:
        self.params = params
        self._k = dict(params.values)  # plain dict: fastest key lookups in the hot path
        self._prepared = {limits: MF61Coefficients.from_values(self._k, limits) for limits in (True, False)}

    @classmethod
    def from_tir(cls, path: str | Path | TirFile) -> TyreModel:
        """Model from a ``.tir`` path or a parsed :class:`TirFile` (raises ``TirError`` on a bad file)."""
        if isinstance(path, TirFile):
            return cls(parameters_from_tir(path))
        return cls(load_parameters(path))

    def with_scaling(self, **factors: float) -> TyreModel:
        """Same tyre with changed coefficients, e.g. ``with_scaling(LMUX=0.75, LMUY=0.75)`` (wet)."""
        return TyreModel(self.params.replace(**factors))

    def coefficients(self, mode: int | Mode = DEFAULT_MODE) -> MF61Coefficients:
        """The prepared coefficients every evaluation of this tyre uses, for ``mode``'s limit checks."""
        return self._prepared[Mode.parse(mode).limits]

    # ---- ranges of validity of the file (open where the file gives none or leaves a limit blank)
    @property
    def fz_nominal_n(self) -> float:
        return self._k["FNOMIN"]

    def _range(self, lo: str, hi: str) -> tuple[float, float]:
        a, b = self._k[lo], self._k[hi]
        return (-np.inf if np.isnan(a) else a), (np.inf if np.isnan(b) else b)

    @property
    def alpha_range_rad(self) -> tuple[float, float]:
        return self._range("ALPMIN", "ALPMAX")

    @property
    def kappa_range(self) -> tuple[float, float]:
        return self._range("KPUMIN", "KPUMAX")

    @property
    def fz_range_n(self) -> tuple[float, float]:
        return self._range("FZMIN", "FZMAX")

    @property
    def gamma_range_rad(self) -> tuple[float, float]:
        return self._range("CAMMIN", "CAMMAX")

    @property
    def pressure_range_pa(self) -> tuple[float, float]:
        return self._range("PRESMIN", "PRESMAX")

    def _defaults(self, vx: ArrayLike | None, p: ArrayLike | None) -> tuple[ArrayLike, ArrayLike]:
        vx_ = self._k["LONGVL"] if vx is None else vx
        if p is None:
            p_: ArrayLike = self._k["INFLPRES"]
        else:
            p_arr = _as_float("p", p)
            p_ = np.where(p_arr == 0, self._k["INFLPRES"], p_arr)  # 0 = file's INFLPRES, as MFeval
        return vx_, p_

    def steady_state(
        self,
        fz: ArrayLike,
        kappa: ArrayLike,
        alpha: ArrayLike,
        gamma: ArrayLike = 0.0,
        phit: ArrayLike = 0.0,
        vx: ArrayLike | None = None,
        p: ArrayLike | None = None,
        mode: int | Mode = DEFAULT_MODE,
    ) -> TyreOutputs:
        """Full steady state. ``fz`` N, ``kappa`` -, ``alpha`` rad, ``gamma`` rad, ``phit`` 1/m,
        ``vx`` m/s (default the file's LONGVL), ``p`` Pa (default or 0: the file's INFLPRES);
        ``mode`` as MFeval's useMode (default 111). All inputs broadcast."""
        m = Mode.parse(mode)
        args, shape = self._inputs(fz, kappa, alpha, gamma, phit, vx, p)
        out = self._evaluate(m, args, shape, tuple(_MFEVAL_NAME[f.name] for f in fields(TyreOutputs)), False)
        values: dict[str, Any] = {f.name: out[_MFEVAL_NAME[f.name]] for f in fields(TyreOutputs)}
        return TyreOutputs(**values)

    def _inputs(
        self,
        fz: ArrayLike,
        kappa: ArrayLike,
        alpha: ArrayLike,
        gamma: ArrayLike,
        phit: ArrayLike,
        vx: ArrayLike | None,
        p: ArrayLike | None,
    ) -> tuple[list[FloatArray], tuple[int, ...]]:
        """The seven model inputs as float arrays (defaults applied, each validated) and their
        broadcast shape; :class:`TyreInputError` when they do not broadcast."""
        vx_, p_ = self._defaults(vx, p)
        args = [
            _as_float(n, v)
            for n, v in (
                ("fz", fz),
                ("kappa", kappa),
                ("alpha", alpha),
                ("gamma", gamma),
                ("phit", phit),
                ("vx", vx_),
                ("p", p_),
            )
        ]
        try:
            shape = np.broadcast_shapes(*(a.shape for a in args))
        except ValueError as exc:
            raise TyreInputError(f"inputs do not broadcast: {exc}") from None
        return args, shape

    def fx_fy(
        self,
        fz: ArrayLike,
        kappa: ArrayLike,
        alpha: ArrayLike,
        gamma: ArrayLike = 0.0,
        vx: ArrayLike | None = None,
        p: ArrayLike | None = None,
        phit: ArrayLike = 0.0,
        mode: int | Mode = DEFAULT_MODE,
    ) -> tuple[FloatArray, FloatArray]:
        """Combined-slip (Fx, Fy) in N only: the hot path (same equations, nothing else computed).

        Large inputs are processed in blocks of ``_CHUNK`` elements (as :meth:`steady_state`).
        """
        m = Mode.parse(mode)
        args, shape = self._inputs(fz, kappa, alpha, gamma, phit, vx, p)
        out = self._evaluate(m, args, shape, ("fx", "fy"), True)
        return out["fx"], out["fy"]

    def _evaluate(
        self, m: Mode, args: list[FloatArray], shape: tuple[int, ...], names: tuple[str, ...], forces_only: bool
    ) -> dict[str, FloatArray]:
        """The outputs ``names`` (MFeval names) of :func:`evaluate` as arrays of ``shape``, in blocks of
        ``_CHUNK`` elements so that every temporary stays in cache (each point's result is independent of
        the others, so blocking changes nothing)."""
        c = self._prepared[m.limits]
        n = int(np.prod(shape))
        out = {name: np.empty(shape) for name in names}
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if n <= _CHUNK:
                r = evaluate(c, *args, mode=m, forces_only=forces_only)
                for name in names:
                    out[name][...] = r[name]
                return out
            flat = [
                a.reshape(-1)
                if a.size == n
                else (a.reshape(()) if a.size == 1 else np.broadcast_to(a, shape).reshape(-1))
                for a in args
            ]
            views = [out[name].reshape(-1) for name in names]
            for start in range(0, n, _CHUNK):
                sl = slice(start, min(start + _CHUNK, n))
                r = evaluate(c, *[a if a.ndim == 0 else a[sl] for a in flat], mode=m, forces_only=forces_only)
                for name, view in zip(names, views, strict=True):
                    view[sl] = r[name]
        return out


def load_tir(path: str | Path) -> TyreModel:
    """:class:`TyreModel` from a ``.tir`` file (shorthand for :meth:`TyreModel.from_tir`)."""
    return TyreModel.from_tir(path)
