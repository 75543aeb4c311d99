"""Offline navigation filter: the model of :mod:`nav_model` run at the GPS rate, and its RTS smoother.

Between two GPS epochs ("knots") the prediction is linear with known inputs, and the product of the
per-IMU-step transitions of :func:`nav_model.transition` is closed-form (see the comment above
:class:`StepModel`): the Kalman loop (:func:`filter_knots`) runs once per GPS epoch instead of once
per IMU sample, with the gate and the Joseph update of :func:`nav_model.apply_measurement`, the
equations of the live filter (:class:`~suspension_analysis.fusion.live_nav.LiveNavigationFilter`),
compiled (:mod:`suspension_analysis.fusion.kernels`; :func:`filter_knots_python` makes the live
filter's calls and test_fusion_kernels pins the two equal); the
IMU-rate trajectory is then rebuilt exactly (:func:`propagate_steps`), forward or smoothed
(:func:`rts_smooth_adjoint`, :func:`smoothed_noise`). test_fusion_nav_equivalence pins this
forward pass, the live filter and filterpy's ``KalmanFilter`` stepped per IMU sample equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from suspension_analysis._jit import available as jit_available
from suspension_analysis.fusion.attitude import segment_sums
from suspension_analysis.fusion.nav_model import (
    DIM_X,
    FilterConfig,
    FilterCounters,
    apply_measurement,
    coupling,
    gps_bias_decay,
    gps_bias_noise,
    measurement_matrices,
    walk_densities,
    white_acceleration_noise,
)

FloatArray = NDArray[np.float64]

_I3 = np.eye(3)

COMPILED_MIN_EPOCHS = 10_000
"""Filter epochs from which :func:`filter_knots` and :func:`rts_smooth_adjoint` run compiled
(:mod:`suspension_analysis.fusion.kernels`): they save ~25 us an epoch, and importing numba and
loading the kernels costs ~0.25 s per process, so a short session (a few laps: ~2000 epochs) keeps
the Python loops (as does any session where numba is not installed)."""

__all__ = [
    "FilterConfig",
    "KnotRun",
    "StepModel",
    "filter_knots",
    "filter_knots_python",
    "interval_models",
    "propagate_steps",
    "rts_smooth_adjoint",
    "smoothed_noise",
    "step_model",
]


# ------------------------------------------------------------------ offline: filter at the GPS rate
#
# Between two GPS measurements the prediction is linear with known inputs, and the state model has
# a structure that makes the product of the per-IMU-step transitions closed-form: with
# theta = [b, eps] (constant but for its random walk) and G_l = [R_l, [f_l]x] (3, 6) the coupling of
# step l,
#
#   v_l = v_{l-1} + dt_l (a_l - G_l theta),   p_l = p_{l-1} + dt_l v_{l-1} + dt_l^2/2 (a_l - G_l theta),
#
# so over the steps l = s+1..e of an interval (T = t_e - t_s, c_l = dt_l^2/2 + dt_l (t_e - t_l)):
#
#   Phi = [[I, T I, -A_p], [0, I, -A_v], [0, 0, I]],  A_v = sum dt_l G_l,  A_p = sum c_l G_l,
#   u   = [sum c_l a_l, sum dt_l a_l, 0],
#   Q   = sum_l Phi_{e<-l} Q_l Phi_{e<-l}^T
#       = Q_pv(T)  (the white-acceleration model discretises exactly, so its pieces compose)
#         + sum_l dt_l M_l D M_l^T,  M_l = [-A_p(l); -A_v(l); I6], D = diag(walk_densities),
#
# A(l) the same sums over the steps after l. The receiver error beta is decoupled from the rest (it
# neither drives nor is driven by p, v, theta): its block of Phi is exp(-T / tau) I and of Q
# sigma^2 (1 - exp(-2 T / tau)) per axis (the Gauss-Markov discretisation composes exactly), with no
# cross terms. All are segment sums over the IMU steps (vectorised), and the Kalman loop runs once
# per GPS epoch ("knot") instead of once per IMU sample: the same filter, to rounding
# (test_fusion_nav_equivalence compares it with the per-step filter). The knots are the IMU steps
# carrying measurements, plus one every ``offline_max_knot_s`` through outages.
#
# The IMU-rate trajectory is reconstructed exactly: the forward (filtered) state between knots is the
# prediction from the last knot; the smoothed one integrates the same dynamics from the smoothed knot
# state with the smoothed process noise w_l = Q_l Phi_{e<-l}^T lambda_e, lambda_e =
# P_{e|s}^{-1} (x^s_e - x_{e|s}) (the RTS recursion over steps without a measurement, unrolled: it
# reproduces x^s_e at the next knot); for beta, beta_l = d_l beta_{l-1} + w_l unrolls to
# beta_l = D_l (beta_s + sum_{j<=l} w_j / D_j), D_l = exp(-(t_l - t_s) / tau), and its smoothed noise
# is sigma^2 (1 - d_l^2) exp(-(t_e - t_l) / tau) lambda_beta. The covariances at the IMU stamps are
# interpolated linearly in time between knots (at most ~0.1 s apart): the exact per-sample covariance
# would cost a 15x15 product chain per sample, and these covariances only feed the odometry messages
# and the report's uncertainty, for which a 0.1 s interpolation of a smooth quantity is far inside
# its own accuracy.


@dataclass(frozen=True)
class StepModel:
    """Per-IMU-step inputs of the navigation model. Step l goes from sample l to l+1.

    Attributes:
        t: sample stamps (N,), s.
        dt: step lengths (N-1,), s.
        a: mean ENU acceleration over each step, gravity removed (N-1, 3), m/s^2.
        g: coupling G = [R, [f_enu]x] of the bias and attitude error (N-1, 3, 6) (R at the end sample).
    """

    t: FloatArray
    dt: FloatArray
    a: FloatArray
    g: FloatArray


def step_model(t: FloatArray, accel_enu: FloatArray, rot: FloatArray, gravity_mps2: float) -> StepModel:
    """:class:`StepModel` from stamps (N,), ENU acceleration (N, 3) m/s^2 and attitude (N, 3, 3):
    the discretisation of the live filter (mean acceleration over the step, attitude at its end,
    :func:`nav_model.coupling` of the specific force ``a + g e_up``)."""
    a = 0.5 * (accel_enu[1:] + accel_enu[:-1])
    return StepModel(t, np.diff(t), a, coupling(rot[1:], a + np.array([0.0, 0.0, gravity_mps2])))


def _segments_of(knots: NDArray[np.intp], n_steps: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Interval index of every step (N-1,) and the first step of each interval (K-1,)."""
    seg = np.repeat(np.arange(knots.size - 1), np.diff(knots))
    return seg, knots[:-1]


def _seg_cumsum(x: FloatArray, starts: NDArray[np.intp], seg: NDArray[np.intp]) -> FloatArray:
    """Inclusive cumulative sum of x (M, ...) restarting at every segment start."""
    c = np.cumsum(x, axis=0)
    off = np.zeros((starts.size,) + x.shape[1:])
    off[1:] = c[starts[1:] - 1]
    return np.asarray(c - off[seg])


def _knot_chunks(knots: NDArray[np.intp], chunk_steps: int) -> list[tuple[int, int]]:
    """Ranges (i0, i1) of intervals (knot i0 to knot i1) of about ``chunk_steps`` IMU steps each, at
    least one interval each, covering all intervals: the per-step arrays of one range stay small
    (cache, and no page-faulted temporaries of a whole session: time linear in the session length)."""
    k = knots.size - 1
    out: list[tuple[int, int]] = []
    i0 = 0
    while i0 < k:
        i1 = int(np.searchsorted(knots, knots[i0] + chunk_steps, side="right")) - 1
        i1 = min(max(i1, i0 + 1), k)
        out.append((i0, i1))
        i0 = i1
    return out


def _sub_model(model: StepModel, s0: int, s1: int) -> StepModel:
    """The steps s0..s1-1 (samples s0..s1) of ``model``."""
    return StepModel(model.t[s0 : s1 + 1], model.dt[s0:s1], model.a[s0:s1], model.g[s0:s1])


def interval_models(
    model: StepModel, knots: NDArray[np.intp], config: FilterConfig, chunk_steps: int = 65536
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Transition (K-1, 15, 15), input (K-1, 15) and process noise (K-1, 15, 15) from each knot
    (sample index, increasing, first 0) to the next; see the comment above. Computed in chunks of
    about ``chunk_steps`` IMU steps (bounded memory on long sessions)."""
    k = knots.size - 1
    phi = np.broadcast_to(np.eye(DIM_X), (k, DIM_X, DIM_X)).copy()
    bu = np.zeros((k, DIM_X))
    q = np.zeros((k, DIM_X, DIM_X))
    s_a = config.accel_noise_mps2_rthz**2
    d = walk_densities(config)
    for i0, i1 in _knot_chunks(knots, chunk_steps):
        kn = knots[i0 : i1 + 1] - knots[i0]
        sl = slice(int(knots[i0]), int(knots[i1]))
        dt, a, g, t_end = model.dt[sl], model.a[sl], model.g[sl], model.t[sl.start + 1 : sl.stop + 1]
        seg, starts = _segments_of(kn, dt.size)
        te = model.t[knots[i0 + 1 : i1 + 1]]
        c = 0.5 * dt * dt + dt * (te[seg] - t_end)
        # Rows 0:3 the position coupling c_l G_l, rows 3:6 the velocity coupling dt_l G_l, in one
        # (n, 6, 6) array so that the interval sums and prefixes are one call each.
        cdg = np.empty((dt.size, 6, 6))
        np.multiply(c[:, None, None], g, out=cdg[:, 0:3])
        np.multiply(dt[:, None, None], g, out=cdg[:, 3:6])
        tot = segment_sums(cdg, starts)  # [A_p; A_v] per interval
        big_t = model.t[knots[i0 + 1 : i1 + 1]] - model.t[knots[i0:i1]]
        ph = phi[i0:i1]
        ph[:, 0:3, 3:6] = big_t[:, None, None] * _I3
        ph[:, 0:6, 6:12] = -tot
        bu[i0:i1, 0:3] = segment_sums(a, starts, c)
        bu[i0:i1, 3:6] = segment_sums(a, starts, dt)
        # Sums over the steps after each step, within its interval: interval total - inclusive
        # prefix, the prefix a running sum restarted per interval (global cumsum minus its value
        # before the interval's first step, folded into the total).
        csum = np.cumsum(cdg, axis=0)
        base = tot.copy()
        base[1:] += csum[starts[1:] - 1]
        m = base[seg]
        m -= csum
        md = m * (dt[:, None, None] * d[None, None, :])
        qq = q[i0:i1]
        qq[:, 0:6, 0:6] = segment_sums(md @ np.swapaxes(m, 1, 2), starts)
        qq[:, 0:6, 6:12] = -segment_sums(md, starts)
        qq[:, 6:12, 0:6] = np.swapaxes(qq[:, 0:6, 6:12], 1, 2)
        pp, pv, vv = white_acceleration_noise(big_t[:, None, None], s_a)
        qq[:, 0:3, 0:3] += pp * _I3
        qq[:, 0:3, 3:6] += pv * _I3
        qq[:, 3:6, 0:3] += pv * _I3
        qq[:, 3:6, 3:6] += vv * _I3
        qq[:, 6:12, 6:12] += big_t[:, None, None] * np.diag(d)
        ix = np.arange(12, 15)
        ph[:, ix, ix] = gps_bias_decay(big_t, config)[:, None]
        qq[:, ix, ix] = gps_bias_noise(big_t, config)
    return phi, bu, q


def propagate_steps(
    model: StepModel,
    knots: NDArray[np.intp],
    x_start: FloatArray,
    config: FilterConfig,
    noise: FloatArray | None = None,
    chunk_steps: int = 65536,
) -> FloatArray:
    """States (N, 15) at every sample: from ``x_start`` (K-1, 15) at each knot, the model integrated
    over the steps to the next knot, with the process noise ``noise`` (N-1, 15) (the smoothed
    estimate of w_l, entering at the end of step l) or none (prediction). Sample 0 is x_start[0];
    a knot sample gets the value propagated from the previous knot. The intervals are independent:
    computed in ranges of about ``chunk_steps`` IMU steps (:func:`_knot_chunks`)."""
    out = np.empty((model.dt.size + 1, DIM_X))
    out[0] = x_start[0]
    for i0, i1 in _knot_chunks(knots, chunk_steps):
        s0, s1 = int(knots[i0]), int(knots[i1])
        sub = _sub_model(model, s0, s1)
        w = None if noise is None else noise[s0:s1]
        out[s0 + 1 : s1 + 1] = _propagate_range(sub, knots[i0 : i1 + 1] - s0, x_start[i0:i1], w, config)
    return out


def _propagate_range(
    model: StepModel, knots: NDArray[np.intp], x_start: FloatArray, noise: FloatArray | None, config: FilterConfig
) -> FloatArray:
    """:func:`propagate_steps` over one range (knots rebased to its first sample): the states after
    each of its steps (n, 15)."""
    seg, starts = _segments_of(knots, model.dt.size)
    w = np.zeros((model.dt.size, DIM_X)) if noise is None else noise
    dt = model.dt[:, None]
    x0 = x_start[seg]
    theta_after = x0[:, 6:12] + _seg_cumsum(w[:, 6:12], starts, seg)
    theta_prev = theta_after - w[:, 6:12]
    acc = model.a - np.einsum("nij,nj->ni", model.g, theta_prev)
    dv = dt * acc + w[:, 3:6]
    v_after = x0[:, 3:6] + _seg_cumsum(dv, starts, seg)
    v_prev = v_after - dv
    dp = dt * v_prev + 0.5 * dt * dt * acc + w[:, 0:3]
    p_after = x0[:, 0:3] + _seg_cumsum(dp, starts, seg)
    # beta_l = D_l (beta_s + sum_{j<=l} w_j / D_j), D_l = exp(-(t_l - t_s) / tau) (<= one knot
    # interval, ~0.1 s: 1 / D stays within rounding of 1).
    decay = gps_bias_decay(model.t[1:] - model.t[knots[:-1]][seg], config)[:, None]
    beta_after = x0[:, 12:15] if noise is None else x0[:, 12:15] + _seg_cumsum(w[:, 12:15] / decay, starts, seg)
    out = np.empty((model.dt.size, DIM_X))
    out[:, 0:3], out[:, 3:6], out[:, 6:12], out[:, 12:15] = p_after, v_after, theta_after, decay * beta_after
    return out


def smoothed_noise(
    model: StepModel, knots: NDArray[np.intp], lam: FloatArray, config: FilterConfig, chunk_steps: int = 65536
) -> FloatArray:
    """Smoothed process noise w_l = Q_l Phi_{e<-l}^T lambda_e (N-1, 15) of every step, lambda_e
    (K-1, 15) the RTS adjoint at the end knot of each interval (see the comment above); in ranges
    of about ``chunk_steps`` IMU steps as :func:`propagate_steps`."""
    w = np.empty((model.dt.size, DIM_X))
    for i0, i1 in _knot_chunks(knots, chunk_steps):
        s0, s1 = int(knots[i0]), int(knots[i1])
        w[s0:s1] = _noise_range(_sub_model(model, s0, s1), knots[i0 : i1 + 1] - s0, lam[i0:i1], config)
    return w


def _noise_range(model: StepModel, knots: NDArray[np.intp], lam: FloatArray, config: FilterConfig) -> FloatArray:
    """:func:`smoothed_noise` over one range (knots rebased to its first sample)."""
    seg, starts = _segments_of(knots, model.dt.size)
    dt = model.dt
    t_end = model.t[1:]
    te = model.t[knots[1:]][seg]
    lp, lv, lth = lam[seg, 0:3], lam[seg, 3:6], lam[seg, 6:12]
    c = 0.5 * dt * dt + dt * (te - t_end)
    gt = np.swapaxes(model.g, 1, 2)
    h = np.einsum("nij,nj->ni", gt, c[:, None] * lp + dt[:, None] * lv)
    total = segment_sums(h, starts)
    # Phi_{e<-l}^T lambda: (l_p, (t_e - t_l) l_p + l_v, l_th - A_p(l)^T l_p - A_v(l)^T l_v).
    lth_l = lth - (total[seg] - _seg_cumsum(h, starts, seg))
    lv_l = (te - t_end)[:, None] * lp + lv
    s_a = config.accel_noise_mps2_rthz**2
    d = walk_densities(config)
    w = np.empty((dt.size, DIM_X))
    d1 = dt[:, None]
    pp, pv, vv = white_acceleration_noise(d1, s_a)
    w[:, 0:3] = pp * lp + pv * lv_l
    w[:, 3:6] = pv * lp + vv * lv_l
    w[:, 6:12] = d1 * d[None, :] * lth_l
    w[:, 12:15] = gps_bias_noise(dt, config) * gps_bias_decay(te - t_end, config)[:, None] * lam[seg, 12:15]
    return w


def _rts_recursion(
    x: FloatArray, p: FloatArray, x_prior: FloatArray, p_prior: FloatArray, c: FloatArray, ct: FloatArray,
    compiled: bool,
) -> tuple[FloatArray, FloatArray]:
    """The backward recursion of :func:`rts_smooth_adjoint`: compiled
    (:func:`suspension_analysis.fusion.kernels.rts_recursion`: 0.13 s against 0.25 s of numpy calls
    per 36 000 epochs) or the numpy loop it is tested against."""
    if compiled:
        from suspension_analysis.fusion.kernels import rts_recursion

        def f64(a: FloatArray) -> FloatArray:
            return np.ascontiguousarray(a, dtype=np.float64)

        xs_c, ps_c = rts_recursion(f64(x), f64(p), f64(x_prior), f64(p_prior), f64(c), f64(ct))
        return xs_c, ps_c
    # The recursion on lists of row views (indexing a 3-D array per step costs more than the 15x15
    # products themselves); results collected in reverse and stacked once.
    xl, pl, xpl, ppl, cl, ctl = list(x), list(p), list(x_prior), list(p_prior), list(c), list(ct)
    x_next, p_next = xl[-1], pl[-1]
    xs_rev, ps_rev = [x_next], [p_next]
    for k in range(x.shape[0] - 2, -1, -1):
        ck = cl[k]
        x_next = xl[k] + ck @ (x_next - xpl[k + 1])
        p_next = pl[k] + ck @ (p_next - ppl[k + 1]) @ ctl[k]
        xs_rev.append(x_next)
        ps_rev.append(p_next)
    return np.array(xs_rev[::-1]), np.array(ps_rev[::-1])


def rts_smooth_adjoint(
    x: FloatArray,
    p: FloatArray,
    x_prior: FloatArray,
    p_prior: FloatArray,
    f: FloatArray,
    *,
    compiled: bool | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Rauch-Tung-Striebel smoother over a recorded forward pass, and its adjoint.

    Args:
        x, p: filtered states (N, n) and covariances (N, n, n) after the updates of each epoch.
        x_prior, p_prior: predicted states/covariances of each epoch before its updates
            (entry k is the prediction from k-1 to k; entry 0 is unused).
        f: transitions (N, n, n), entry k from k-1 to k.

        compiled: the backward recursion compiled (numba) or as a numpy loop (the reference); None:
            compiled from :data:`COMPILED_MIN_EPOCHS` epochs.

    Returns:
        Smoothed states (N, n), covariances (N, n, n) and the RTS adjoint (N-1, n).

    ``C_k = P_k F_{k+1}^T P_{k+1|k}^{-1}``,
    ``x^s_k = x_k + C_k (x^s_{k+1} - x_{k+1|k})``, ``P^s_k = P_k + C_k (P^s_{k+1} - P_{k+1|k}) C_k^T``,
    from the recorded priors (filterpy's ``rts_smoother`` re-predicts ``F x_k`` without the control
    input that drives this filter). The adjoint ``lambda_k = P_{k|k-1}^-1 (x^s_k - x_{k|k-1})`` (N-1, n) for
    k = 1..N-1 (the smoothed process noise of the interval ending at k is ``Q Phi^T lambda_k``). The
    batched inverse of the priors serves both the gains and the adjoint (one LU per prior instead of two
    solves; the priors are covariances of a well-conditioned filter; test_fusion_filter compares the
    smoother with filterpy's on a model without control input)."""
    n = x.shape[0]
    if n < 2:
        return x.copy(), p.copy(), np.zeros((0, x.shape[1]))
    p_inv = np.linalg.inv(p_prior[1:])
    # C_k^T = P_{k+1|k}^{-1} F_{k+1} P_k  (P symmetric), batched.
    ct = p_inv @ (f[1:] @ p[:-1])
    c = np.swapaxes(ct, 1, 2)
    if compiled is None:
        compiled = n >= COMPILED_MIN_EPOCHS and jit_available()
    xs, ps = _rts_recursion(x, p, x_prior, p_prior, c, ct, compiled)
    ps = 0.5 * (ps + np.swapaxes(ps, 1, 2))
    lam = np.einsum("kij,kj->ki", p_inv, xs[1:] - x_prior[1:])
    return xs, ps, np.asarray(lam, np.float64)


@dataclass
class KnotRun:
    """Record of :func:`filter_knots`: priors and posteriors (K, 15) / (K, 15, 15) at the knots
    (entry 0 = the initial state), and for each measurement whether the gate accepted it."""

    x_prior: FloatArray
    p_prior: FloatArray
    x_post: FloatArray
    p_post: FloatArray
    accepted: NDArray[np.bool_]
    counters: FilterCounters


def filter_knots(
    x0: FloatArray,
    p0: FloatArray,
    phi: FloatArray,
    bu: FloatArray,
    q: FloatArray,
    knot_t: FloatArray,
    meas_knot: NDArray[np.intp],
    meas_kind_pos: NDArray[np.bool_],
    meas_t: FloatArray,
    meas_z: FloatArray,
    meas_cov: FloatArray,
    config: FilterConfig,
) -> KnotRun:
    """The forward filter over the knots (K,): predict with the interval models (phi, bu, q: (K-1, ...)
    from :func:`interval_models`), then the measurements of that knot in their order (``meas_knot``
    (M,) knot index of each, nondecreasing; ``meas_t`` (M,) s, ``meas_z`` (M, 3), ``meas_cov``
    (M, 3, 3) cleaned), each gated and applied as :func:`nav_model.apply_measurement` (gate with forced
    accepts, Joseph update) with H of :func:`nav_model.measurement_matrices` at the lag from the knot's
    stamp.

    A tight loop over the GPS epochs (36 000 on a one-hour session): compiled
    (:func:`suspension_analysis.fusion.kernels.knot_filter`: 0.4 s for that hour against 1.2 s) from
    :data:`COMPILED_MIN_EPOCHS` epochs, else :func:`filter_knots_python`, the same loop through
    ``apply_measurement``."""
    k = knot_t.size
    if k < COMPILED_MIN_EPOCHS or not jit_available():
        return filter_knots_python(x0, p0, phi, bu, q, knot_t, meas_knot, meas_kind_pos, meas_t, meas_z, meas_cov,
                                   config)
    from suspension_analysis.fusion.kernels import knot_filter

    bounds = np.searchsorted(meas_knot, np.arange(k + 1), side="left").astype(np.int64)
    lag = np.asarray(meas_t, dtype=np.float64) - knot_t[np.minimum(meas_knot, k - 1)]
    h = np.ascontiguousarray(measurement_matrices(meas_kind_pos, lag))
    counters = np.zeros(7, np.int64)
    xs_p, ps_p, xs, ps, accepted = knot_filter(
        np.ascontiguousarray(x0, dtype=np.float64), np.ascontiguousarray(p0, dtype=np.float64),
        np.ascontiguousarray(phi, dtype=np.float64), np.ascontiguousarray(bu, dtype=np.float64),
        np.ascontiguousarray(q, dtype=np.float64), bounds, np.ascontiguousarray(meas_kind_pos, dtype=np.bool_),
        h, np.ascontiguousarray(meas_z, dtype=np.float64).reshape(-1, 3),
        np.ascontiguousarray(meas_cov, dtype=np.float64).reshape(-1, 3, 3), float(config.gate_chi2),
        int(config.max_consecutive_rejections), counters)
    cnt = FilterCounters(*(int(v) for v in counters))
    return KnotRun(xs_p, ps_p, xs, ps, accepted, cnt)


def filter_knots_python(
    x0: FloatArray,
    p0: FloatArray,
    phi: FloatArray,
    bu: FloatArray,
    q: FloatArray,
    knot_t: FloatArray,
    meas_knot: NDArray[np.intp],
    meas_kind_pos: NDArray[np.bool_],
    meas_t: FloatArray,
    meas_z: FloatArray,
    meas_cov: FloatArray,
    config: FilterConfig,
) -> KnotRun:
    """The forward filter over the knots (K,): predict with the interval models (phi, bu, q: (K-1, ...)
    from :func:`interval_models`), then the measurements of that knot in their order (``meas_knot``
    (M,) knot index of each, nondecreasing; ``meas_t`` (M,) s, ``meas_z`` (M, 3), ``meas_cov``
    (M, 3, 3) cleaned), each through :func:`nav_model.apply_measurement` (gate with forced accepts,
    Joseph update) with H of :func:`nav_model.measurement_matrices` at the lag from the knot's stamp.

    The loop in Python, one :func:`nav_model.apply_measurement` call per measurement (the calls the live
    filter makes): the reference :func:`filter_knots` (compiled) is tested against."""
    k = knot_t.size
    x, p = np.asarray(x0, dtype=np.float64).copy(), np.asarray(p0, dtype=np.float64).copy()
    xs_p: list[FloatArray] = [x]
    ps_p: list[FloatArray] = [p]
    xs: list[FloatArray] = [x]
    ps: list[FloatArray] = [p]
    accepted = np.zeros(meas_t.size, dtype=bool)
    cnt = FilterCounters()
    bounds = np.searchsorted(meas_knot, np.arange(k + 1), side="left").tolist()
    kinds = meas_kind_pos.tolist()
    lag = np.asarray(meas_t, dtype=np.float64) - knot_t[np.minimum(meas_knot, k - 1)]
    h_list = list(measurement_matrices(meas_kind_pos, lag))
    zs = list(np.asarray(meas_z, dtype=np.float64))
    rs = list(np.asarray(meas_cov, dtype=np.float64))
    for i in range(1, k):
        ph = phi[i - 1]
        x = ph @ x + bu[i - 1]
        p = ph @ p @ ph.T + q[i - 1]
        xs_p.append(x)
        ps_p.append(p)
        for j in range(bounds[i], bounds[i + 1]):
            x, p, accepted[j] = apply_measurement(x, p, h_list[j], zs[j], rs[j], kinds[j], cnt, config)
        xs.append(x)
        ps.append(p)
    return KnotRun(np.array(xs_p), np.array(ps_p), np.array(xs), np.array(ps), accepted, cnt)


# ---------------------------------------------------------------------------- the offline session filter
@dataclass(frozen=True)
class Measurements:
    """GPS measurements for the offline filter, in the order they are applied within a step.

    Attributes:
        t: measurement times (M,), s (stamp minus latency).
        is_pos: position (True) or velocity (M,).
        z: values (M, 3), ENU, of the body origin (lever arm removed): m or m/s.
        cov: cleaned covariances (M, 3, 3) (:func:`nav_model.clean_covariances`).
    """

    t: FloatArray
    is_pos: NDArray[np.bool_]
    z: FloatArray
    cov: FloatArray


def filter_epochs(t: FloatArray, meas_step: NDArray[np.intp], max_knot_s: float) -> NDArray[np.intp]:
    """Epochs ("knots") of the offline filter (sample indices): 0, the last sample, every sample
    carrying a measurement, and through gaps longer than ``max_knot_s`` one every ``max_knot_s``."""
    base = np.unique(np.concatenate([[0, t.size - 1], meas_step])).astype(np.intp)
    tb = t[base]
    marks = t[0] + max_knot_s * np.arange(1, int((t[-1] - t[0]) / max_knot_s) + 1)
    j = np.clip(np.searchsorted(tb, marks), 1, tb.size - 1)
    marks = marks[tb[j] - tb[j - 1] > max_knot_s]
    extra = np.clip(np.searchsorted(t, marks), 0, t.size - 1)
    return np.unique(np.concatenate([base, extra])).astype(np.intp)


def _interp_cov(
    t: FloatArray, knots: NDArray[np.intp], left: FloatArray, right: FloatArray, at_knot: FloatArray
) -> FloatArray:
    """Covariances (N, ...) at the samples, linear in time from ``left`` (K-1, ...) at the start of
    each interval to ``right`` at its end; ``at_knot`` (K, ...) at the knot samples themselves."""
    seg = np.repeat(np.arange(knots.size - 1), np.diff(knots))
    ts, te = t[knots[:-1]][seg], t[knots[1:]][seg]
    a = ((t[1:] - ts) / (te - ts)).reshape((-1,) + (1,) * (left.ndim - 1))
    out = np.empty((t.size,) + left.shape[1:])
    # left + a (right - left): the difference per interval first (K-1 rows), then two gathers, one
    # product and an in-place sum over the N samples (half the temporaries of (1 - a) L + a R).
    np.take(left, seg, axis=0, out=out[1:])
    out[1:] += a * (right - left)[seg]
    out[knots] = at_knot
    return out


@dataclass(frozen=True)
class ForwardPass:
    """:func:`forward_pass` over a session: the per-step model, the epochs (K,) (sample indices), the
    filter's record at them (:class:`KnotRun`, measurements in epoch order) and, per measurement in
    input order, whether it was accepted (M,)."""

    model: StepModel
    knots: NDArray[np.intp]
    phi: FloatArray
    run: KnotRun
    accepted: NDArray[np.bool_]


def forward_pass(
    t: FloatArray,
    accel_enu: FloatArray,
    rot: FloatArray,
    meas: Measurements,
    x0: FloatArray,
    p0: FloatArray,
    config: FilterConfig,
    gravity_mps2: float,
) -> ForwardPass:
    """The navigation filter over a session, from ``x0`` (15,), ``p0`` (15, 15) at ``t[0]``: stamps
    (N,) s, ENU acceleration with gravity removed (N, 3) m/s^2, attitude (N, 3, 3) body -> ENU.
    Each measurement is applied at the first IMU step at or after its time (as the live filter),
    those of one step in their input order; the filter runs at those epochs (:func:`filter_epochs`)
    with the interval models, so its state at each epoch is the per-IMU-step filter's."""
    step_of = np.searchsorted(t, meas.t, side="left").astype(np.intp)
    knots = filter_epochs(t, step_of, config.offline_max_knot_s)
    meas_knot = np.searchsorted(knots, step_of).astype(np.intp)
    order = np.argsort(meas_knot, kind="stable")
    model = step_model(t, accel_enu, rot, gravity_mps2)
    phi, bu, q = interval_models(model, knots, config)
    run = filter_knots(
        x0,
        p0,
        phi,
        bu,
        q,
        t[knots],
        meas_knot[order],
        meas.is_pos[order],
        meas.t[order],
        meas.z[order],
        meas.cov[order],
        config,
    )
    accepted = np.zeros(meas.t.size, dtype=bool)
    accepted[order] = run.accepted
    return ForwardPass(model, knots, phi, run, accepted)


@dataclass(frozen=True)
class SessionTrack:
    """Navigation states of a session at the IMU samples (N = samples).

    Attributes:
        x: states (N, 15) (see :mod:`nav_model`).
        position_cov_m2, velocity_cov_m2ps2: covariances (N, 3, 3) (interpolated in time between the
            filter epochs); (0, 3, 3) when not requested.
        accepted: per measurement (M,), input order, whether the gate accepted it.
    """

    x: FloatArray
    position_cov_m2: FloatArray
    velocity_cov_m2ps2: FloatArray
    accepted: NDArray[np.bool_]


def filter_session(
    t: FloatArray,
    accel_enu: FloatArray,
    rot: FloatArray,
    meas: Measurements,
    x0: FloatArray,
    p0: FloatArray,
    config: FilterConfig,
    gravity_mps2: float,
    *,
    smooth: bool,
    covariances: bool = True,
    centre_gps_error: bool = False,
) -> SessionTrack:
    """:func:`forward_pass`, then the IMU-rate trajectory: the forward state (the prediction from the
    last epoch between epochs) or, ``smooth``, the RTS-smoothed one (smoothed epochs and the smoothed
    process noise between them); see the comment above :class:`StepModel`. ``covariances=False``
    skips the IMU-rate covariances (a pass that only feeds the next pass's reference).

    ``centre_gps_error`` (smoothed only): the session mean of the receiver error ``beta`` is not
    observable (a constant added to ``beta`` and taken from ``p`` fits every measurement alike); the
    smoother splits it by the Gauss-Markov prior, which weights the session's ends (the stationary
    process's precision is larger there), so the split moves with the shape of the observed variation
    (by up to its size). With ``centre_gps_error`` the smoothed ``beta`` is shifted along that
    unobservable direction to zero mean over the accepted position fixes (``p`` by the opposite
    amount; the fit to the measurements and the covariances unchanged): the fused track's mean is the
    fixes' mean, its mean error the receiver's session-mean error."""
    fp = forward_pass(t, accel_enu, rot, meas, x0, p0, config, gravity_mps2)
    model, knots, run = fp.model, fp.knots, fp.run
    if smooth:
        phi_full = np.concatenate([np.eye(DIM_X)[None], fp.phi], axis=0)
        xs_k, ps_k, lam = rts_smooth_adjoint(run.x_post, run.p_post, run.x_prior, run.p_prior, phi_full)
        x = propagate_steps(model, knots, xs_k[:-1], config, smoothed_noise(model, knots, lam, config))
        x[knots] = xs_k
        if centre_gps_error:
            at = np.searchsorted(t, meas.t[meas.is_pos & fp.accepted], side="left")
            if at.size:
                mean = x[at, 12:15].mean(axis=0)
                x[:, 0:3] += mean
                x[:, 12:15] -= mean
        p_left, p_right, p_knot = ps_k[:-1], ps_k[1:], ps_k
    else:
        x = propagate_steps(model, knots, run.x_post[:-1], config)
        x[knots] = run.x_post
        p_left, p_right, p_knot = run.p_post[:-1], run.p_prior[1:], run.p_post
    if not covariances:
        return SessionTrack(x, np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), fp.accepted)
    pos_cov = _interp_cov(t, knots, p_left[:, 0:3, 0:3], p_right[:, 0:3, 0:3], p_knot[:, 0:3, 0:3])
    vel_cov = _interp_cov(t, knots, p_left[:, 3:6, 3:6], p_right[:, 3:6, 3:6], p_knot[:, 3:6, 3:6])
    return SessionTrack(x, pos_cov, vel_cov, fp.accepted)
