"""Joint fit of the four potentiometer offsets and the aero coefficients from the potentiometer loads.

Without a standstill and without measured static readings the offsets must come from the running
car. The potentiometer loads are affine in the damper offsets ``x_0`` (``Fz_pot = Fz_pot(0) - J x_0``,
:func:`~suspension_analysis.chassis.loads.offset_jacobian`), and the model's aero terms are linear in
the aero coefficients: per corner ``i`` and sample ``n``, with ``q = rho v^2 / 2`` and drag ``D``,

    Fz_pot(0)_i - Fz_model,no aero_i = (J x_0)_i + q CzA_f F_i / 2 + q CzA_r R_i / 2 + (D / L) h_d (R_i - F_i) / 2
                                      - s_i M_roll (F_i / t_f - R_i / t_r) delta

(``F``, ``R`` the front and rear corner indicators, ``s_i`` +1 left / -1 right, ``L`` the wheelbase,
``t`` the tracks, ``h_d`` the drag height; the no-aero model has zero CzA and drag acting at the road).
The last term is the one model error that does not average out over a lap and would otherwise go into
the offsets: a circuit turns more one way than the other, so a wrong split of the lateral load transfer
between the axles (roll stiffness, roll centres) biases the mean front and rear roll. ``delta`` moves a
share of the roll moment ``M_roll = m h f_y`` from the rear axle to the front; it varies with ``f_y`` and
its sign, offsets do not. Eight parameters ``theta = (x_0 [mm], CzA_f, CzA_r, h_d, delta)``, solved by
weighted linear least squares (row weights the inverse variance of the no-aero model) with a Gaussian
prior on the last four (and a flat one, :data:`OFFSET_PRIOR_STD_M`, on the offsets).

Identifiability: the offsets are constant per corner while downforce grows with ``q``, so offsets and
CzA separate as soon as the speed varies (a session at one speed would confuse them; the prior then
holds CzA near the vehicle file). The drag height is not identifiable from these rows: its column is
``(CdA / L)`` times the difference of the two CzA columns (drag, like downforce, grows with ``q``), so
only ``CzA_f - CdA h_d / L`` and ``CzA_r + CdA h_d / L`` are seen; ``h_d`` keeps its prior (the vehicle
file's value, :data:`DRAG_HEIGHT_PRIOR_STD_M`) and that prior's spread goes into the σ of the CzA split.
Total CzA is identified whatever ``h_d`` is.

The fit is recursive least squares in information form (the sums ``P + sum A^T W A`` and
``P theta_p + sum A^T W y``, exact batch least squares over the rows so far): :class:`AeroOffsetFit`
runs it live and on the offline causal path (the same additions in the same order), and the offline
smoothed estimate is its value after the last row, with σ from the residuals (:func:`fit_summary`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64
from suspension_analysis.chassis.model_errors import ChassisModelError

FRONT = np.array([1.0, 1.0, 0.0, 0.0])
REAR = np.array([0.0, 0.0, 1.0, 1.0])
LEFT_SIGN = np.array([1.0, -1.0, 1.0, -1.0])
N_PARAM = 8
OFFSET_UNIT_M = 1e-3
"""The offsets are fitted in mm (columns of similar size to the aero ones: better conditioned)."""
CZA_PRIOR_REL_STD = 0.5
"""1-sigma of the CzA prior relative to the vehicle file's value (weak: the data decide)."""
CZA_PRIOR_MIN_STD_M2 = 0.5
"""Smallest 1-sigma of the CzA prior, m^2 (a car filed with no downforce still gets a fitted one)."""
OFFSET_PRIOR_STD_M = 1.0
"""1-sigma of the offsets' prior (at zero), m: no information, it only keeps the sums invertible before
the first complete row."""
DRAG_HEIGHT_PRIOR_STD_M = 0.1
"""1-sigma of the drag-height prior, m (not identifiable from the potentiometer loads: see module)."""
LATERAL_SHIFT_PRIOR_STD = 0.1
"""1-sigma of the prior (at 0) of the share of the roll moment moved to the front axle."""


@dataclass(frozen=True)
class AeroPrior:
    """Gaussian prior of (CzA_front m^2, CzA_rear m^2, drag height m, lateral-transfer shift to the front):
    means and 1-sigma, (4,) each."""

    mean: F64
    std: F64

    @classmethod
    def of(cls, cza_front_m2: float, cza_rear_m2: float, drag_height_m: float) -> AeroPrior:
        """The vehicle file's values with :data:`CZA_PRIOR_REL_STD`, :data:`DRAG_HEIGHT_PRIOR_STD_M` and
        the model's own lateral-transfer split (shift 0, :data:`LATERAL_SHIFT_PRIOR_STD`)."""
        mean = np.array([cza_front_m2, cza_rear_m2, drag_height_m, 0.0], np.float64)
        cz_std = np.maximum(CZA_PRIOR_REL_STD * mean[:2], CZA_PRIOR_MIN_STD_M2)
        return cls(mean, np.array([cz_std[0], cz_std[1], DRAG_HEIGHT_PRIOR_STD_M, LATERAL_SHIFT_PRIOR_STD]))


def fit_design(
    jacobian: F64, q_pa: F64, drag_n: F64, wheelbase_m: float, roll_moment_nm: F64, track_m: tuple[float, float]
) -> F64:
    """(M, 4, 8) design rows of the module's equation for (M,) dynamic pressures, Pa, drags, N, and roll
    moments ``m h f_y``, N m."""
    m = q_pa.shape[0]
    a = np.empty((m, 4, N_PARAM))
    a[:, :, :4] = jacobian[None] * OFFSET_UNIT_M
    a[:, :, 4] = 0.5 * q_pa[:, None] * FRONT[None]
    a[:, :, 5] = 0.5 * q_pa[:, None] * REAR[None]
    a[:, :, 6] = (0.5 / wheelbase_m) * drag_n[:, None] * (REAR - FRONT)[None]
    a[:, :, 7] = roll_moment_nm[:, None] * (-LEFT_SIGN * (FRONT / track_m[0] - REAR / track_m[1]))[None]
    return a


def _contributions(a: F64, w: F64, y: F64, use: npt.NDArray[np.bool_]) -> tuple[F64, F64]:
    """(M, 8, 8) ``A^T W A`` and (M, 8) ``A^T W y`` of each row (zero where ``use`` is False)."""
    wu = np.where(use[:, None], w, 0.0)
    yu = np.where(use[:, None], y, 0.0)
    wa = a * wu[:, :, None]
    return np.einsum("mki,mkj->mij", a, wa), np.einsum("mki,mk->mi", wa, yu)


class AeroOffsetFit:
    """Recursive least squares of the joint offset / aero fit (see the module docstring).

    Args:
        jacobian: (4, 4) offset Jacobian. wheelbase_m: m. prior: :class:`AeroPrior`.
        track_m: (front, rear) tracks, m.
        samples_per_residual: rows per independent residual: the data information is divided by it
            (model errors last a manoeuvre, not one sample), so that the prior keeps its weight and the
            σ are not those of independent samples.
    """

    def __init__(
        self,
        jacobian: F64,
        wheelbase_m: float,
        prior: AeroPrior,
        samples_per_residual: float,
        track_m: tuple[float, float] = (1.0, 1.0),
    ) -> None:
        if not samples_per_residual >= 1.0 or not wheelbase_m > 0:
            raise ChassisModelError("samples_per_residual must be >= 1 and wheelbase_m > 0")
        self.jacobian = np.asarray(jacobian, np.float64)
        self.wheelbase_m = float(wheelbase_m)
        self.track_m = (float(track_m[0]), float(track_m[1]))
        self.prior = prior
        self.kappa = float(samples_per_residual)
        self.prior_info = np.diag(
            np.concatenate([np.full(4, (OFFSET_UNIT_M / OFFSET_PRIOR_STD_M) ** 2), 1.0 / np.square(prior.std)])
        )
        self.info = self.prior_info.copy()
        self.vec = np.zeros(N_PARAM)
        self.vec[4:] = prior.mean / np.square(prior.std)
        self.rows = 0
        self._row = np.zeros((4, N_PARAM))  # the per-sample design row (offset columns constant)
        self._row[:, :4] = self.jacobian * OFFSET_UNIT_M
        self._lateral = -LEFT_SIGN * (FRONT / self.track_m[0] - REAR / self.track_m[1])
        # the row's aero columns (fit_design's) per unit of (q/2, q/2, D/(2 L), m h f_y)
        self._aero_columns = np.column_stack([FRONT, REAR, REAR - FRONT, self._lateral])
        self._j = self.jacobian * OFFSET_UNIT_M

    def design(self, q_pa: F64, drag_n: F64, roll_moment_nm: F64) -> F64:
        """(M, 4, 8) :func:`fit_design` of this car."""
        return fit_design(
            self.jacobian,
            np.asarray(q_pa, np.float64),
            np.asarray(drag_n, np.float64),
            self.wheelbase_m,
            np.asarray(roll_moment_nm, np.float64),
            self.track_m,
        )

    def update(
        self, complete: npt.NDArray[np.bool_], y_n: F64, weight: F64, q_pa: F64, drag_n: F64, roll_moment_nm: F64
    ) -> tuple[F64, F64]:
        """Add M rows (``complete`` (M,) says which count; ``y_n`` (M, 4) zero-offset potentiometer minus
        no-aero model loads, N; ``weight`` (M, 4) their inverse variance, 1/N^2; ``q_pa``, ``drag_n``,
        ``roll_moment_nm`` (M,)).

        Returns:
            ((M, 8) estimate after each row, (M, 4) variance of the offsets' load ``J x_0``, N^2).
        """
        a = self.design(q_pa, drag_n, roll_moment_nm)
        c_info, c_vec = _contributions(a, np.asarray(weight, np.float64) / self.kappa, np.asarray(y_n), complete)
        info = np.cumsum(np.concatenate([self.info[None], c_info]), axis=0)[1:]
        vec = np.cumsum(np.concatenate([self.vec[None], c_vec]), axis=0)[1:]
        self.info, self.vec = info[-1].copy(), vec[-1].copy()
        self.rows += int(np.count_nonzero(complete))
        cov = np.linalg.inv(info)
        theta = np.einsum("mij,mj->mi", cov, vec)
        return theta, self.offset_load_var(cov)

    def step(
        self, complete: bool, y_n: F64, weight: F64, q_pa: float, drag_n: float, roll_moment_nm: float
    ) -> tuple[F64, F64]:
        """One row of :meth:`update` (the same sums, as (4, 8) matrix products: the live node's
        per-sample path, where the batched calls' overhead would dominate): ((8,) estimate, (4,) offset
        load variance)."""
        if complete:
            a = self._row
            scale = np.array([0.5 * q_pa, 0.5 * q_pa, (0.5 / self.wheelbase_m) * drag_n, roll_moment_nm])
            np.multiply(self._aero_columns, scale, out=a[:, 4:])
            wa = a * (np.asarray(weight, np.float64) / self.kappa)[:, None]
            self.info = self.info + a.T @ wa
            self.vec = self.vec + wa.T @ np.asarray(y_n, np.float64)
            self.rows += 1
        cov = np.linalg.inv(self.info)
        return cov @ self.vec, self.offset_load_var(cov)

    def offset_load_var(self, cov: F64) -> F64:
        """(..., 4) variance of ``J x_0``, N^2, from (..., 8, 8) covariances of the estimate."""
        return np.asarray(np.einsum("ik,...kl,il->...i", self._j, cov[..., :4, :4], self._j))

    @property
    def estimate(self) -> F64:
        """(8,) the estimate now (offsets in mm, CzA_f, CzA_r m^2, drag height m, lateral shift)."""
        return np.asarray(np.linalg.solve(self.info, self.vec), np.float64)

    def offsets_m(self, theta: F64) -> F64:
        """(..., 4) damper offsets, m, of estimates (..., 8)."""
        return np.asarray(theta[..., :4] * OFFSET_UNIT_M)


@dataclass
class AeroFit:
    """Whole-session result of the joint fit.

    Attributes:
        offsets_m: (4,) damper offsets, m. offsets_std_m: (4,) their 1-sigma.
        offset_load_var_n2: (4,) variance of the offsets' load ``J x_0``, N^2.
        cza_front_m2, cza_rear_m2, drag_height_m, and ``*_std``: fitted values and 1-sigma.
        cza_m2, balance_front (and std): total CzA and the front share of downforce.
        lateral_shift_front, lateral_shift_front_std: share of the roll moment the data move from the
            rear axle to the front, against the model's split.
        prior: the prior used. rows: complete rows used. residual_rms_n: (4,) RMS residual per corner.
        chi2_reduced: weighted residual square per degree of freedom. samples_per_residual: measured
            from the residuals (:func:`rows_per_independent_residual`).
        identified: per parameter whether the data, not the prior, fixed it (posterior σ below half the prior's).
    """

    offsets_m: F64
    offsets_std_m: F64
    offset_load_var_n2: F64
    cza_front_m2: float
    cza_front_std_m2: float
    cza_rear_m2: float
    cza_rear_std_m2: float
    drag_height_m: float
    drag_height_std_m: float
    cza_m2: float
    cza_std_m2: float
    balance_front: float
    balance_front_std: float
    lateral_shift_front: float
    lateral_shift_front_std: float
    prior: AeroPrior
    rows: int
    residual_rms_n: F64
    chi2_reduced: float
    samples_per_residual: float
    identified: dict[str, bool]


BATCH_ROWS_PER_KAPPA = 8.0
"""Batch length of :func:`rows_per_independent_residual`, in the fit's assumed rows per residual (8 x
0.5 s: a few corners, longer than the model errors last)."""


def rows_per_independent_residual(residual: F64, batch_rows: int) -> float:
    """Rows per independent residual of (M, K) weighted residuals (columns independent): the larger
    of the AR(1) figure ``(1 + rho) / (1 - rho)`` (lag-1 autocorrelation ``rho``) and the batch-means
    one ``B var(batch means) / var`` over batches of ``B = batch_rows`` rows, which also sees errors that
    last a corner (slow drifts the lag-1 figure misses). At least 1."""
    m = residual.shape[0]
    if m < 3:
        return 1.0
    den = float(np.sum(residual * residual))
    rho = min(max(float(np.sum(residual[1:] * residual[:-1])) / den if den > 0 else 0.0, 0.0), 0.999)
    kappa = (1.0 + rho) / (1.0 - rho)
    nb = m // max(batch_rows, 1)
    if batch_rows > 1 and nb >= 4:
        blocks = residual[: nb * batch_rows].reshape(nb, batch_rows, -1).mean(axis=1)
        var = np.var(residual[: nb * batch_rows], axis=0)
        ok = var > 0
        if ok.any():
            kappa = max(kappa, float(batch_rows * np.mean(np.var(blocks, axis=0)[ok] / var[ok])))
    return max(1.0, kappa)


def fit_summary(
    fit: AeroOffsetFit,
    complete: npt.NDArray[np.bool_],
    y_n: F64,
    weight: F64,
    q_pa: F64,
    drag_n: F64,
    roll_moment_nm: F64,
    systematic: Sequence[tuple[F64, float]] = (),
    sensor_systematic: Sequence[tuple[F64, float]] = (),
) -> AeroFit:
    """The smoothed whole-session result of ``fit`` (which has seen these same rows) with σ from its
    residuals: the data information rescaled by the reduced chi-square and by the measured
    rows-per-independent-residual instead of the assumed ``fit.kappa``, plus the spread that
    ``systematic`` model errors cause (each a (M, 4) load group, N, with its relative 1-sigma), and
    for the aero figures (not the offsets' load variance, which the potentiometer σ already hold)
    that of ``sensor_systematic`` (the same form: the potentiometers' own scale errors)."""
    theta = fit.estimate
    a = fit.design(q_pa, drag_n, roll_moment_nm)
    r = (y_n - np.einsum("mki,i->mk", a, theta))[complete]
    w = weight[complete]
    dof = max(1, r.size - N_PARAM)
    chi2 = float(np.sum(w * r * r)) / dof
    rw = r * np.sqrt(w)
    kappa = rows_per_independent_residual(rw, int(round(BATCH_ROWS_PER_KAPPA * fit.kappa)))
    data_info = (fit.info - fit.prior_info) * fit.kappa
    cov = np.linalg.inv(fit.prior_info + data_info / (kappa * max(chi2, 1.0)))
    # Systematic model errors: a relative error e of a whole load group T (fully correlated over the
    # session, e.g. a wrong CoG height scales every transfer) moves the estimate by
    # info^-1 A^T W T / kappa e; its covariance adds to the random part.
    info_inv = np.linalg.inv(fit.info)

    def spread(groups: Sequence[tuple[F64, float]]) -> F64:
        out = np.zeros((N_PARAM, N_PARAM))
        for group, rel in groups:
            g = np.einsum("mki,mk->i", a[complete] * w[:, :, None], group[complete]) / fit.kappa
            d = info_inv @ g
            out += rel**2 * np.outer(d, d)
        return out

    cov_offsets = cov + spread(systematic)
    cov = cov_offsets + spread(sensor_systematic)
    sd = np.sqrt(np.diag(cov))
    cz = theta[4] + theta[5]
    g = np.array([1.0, 1.0])
    cz_var = float(g @ cov[4:6, 4:6] @ g)
    bal = theta[4] / cz if cz > 0 else float("nan")
    gb = np.array([theta[5], -theta[4]]) / cz**2 if cz > 0 else np.full(2, np.nan)
    bal_var = float(gb @ cov[4:6, 4:6] @ gb)
    prior_sd = np.concatenate([np.full(4, np.inf), fit.prior.std])
    names = (
        "offset_fl", "offset_fr", "offset_rl", "offset_rr", "cza_front", "cza_rear", "drag_height", "lateral_shift"
    )  # fmt: skip
    return AeroFit(
        offsets_m=fit.offsets_m(theta),
        offsets_std_m=sd[:4] * OFFSET_UNIT_M,
        offset_load_var_n2=fit.offset_load_var(cov_offsets),
        cza_front_m2=float(theta[4]),
        cza_front_std_m2=float(sd[4]),
        cza_rear_m2=float(theta[5]),
        cza_rear_std_m2=float(sd[5]),
        drag_height_m=float(theta[6]),
        drag_height_std_m=float(sd[6]),
        cza_m2=float(cz),
        cza_std_m2=float(np.sqrt(cz_var)),
        balance_front=float(bal),
        balance_front_std=float(np.sqrt(bal_var)),
        lateral_shift_front=float(theta[7]),
        lateral_shift_front_std=float(sd[7]),
        prior=fit.prior,
        rows=int(np.count_nonzero(complete)),
        residual_rms_n=np.sqrt(np.mean(np.square(r), axis=0)) if r.size else np.full(4, np.nan),
        chi2_reduced=chi2,
        samples_per_residual=float(kappa),
        identified={k: bool(s < 0.5 * p) for k, s, p in zip(names, sd, prior_sd, strict=True)},
    )
