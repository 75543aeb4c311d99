"""Compiled loops of the offline fusion (numba, cached: :mod:`suspension_analysis._jit`).

Each kernel stands for a Python loop over small matrices whose cost is the interpreter's: about 30
numpy calls per GPS epoch at 1-3 us of call overhead each, for products of a few thousand
multiplications (on a one-hour session, Python / compiled: the GPS-rate filter over 36 000 epochs
1.18 / 0.40 CPU s, the smoother's recursion 0.25 / 0.13 s, the attitude's block loop 0.19 / 0.01 s
for each of its three passes over 72 000 blocks). The callers keep the Python paths for short
sessions (``COMPILED_MIN_EPOCHS``, ``COMPILED_MIN_BLOCKS``: numba's import and the kernels' loading
cost ~0.25 s per process). The equations are
those of the Python paths they stand for (:func:`kalman.filter_knots_python`, which makes the live
filter's :func:`nav_model.apply_measurement` calls; the recursion of
:func:`kalman.rts_smooth_adjoint`; :func:`attitude.block_loop`, compiled as it stands);
test_fusion_kernels pins each kernel to its Python path. Imported only by the offline functions (function-level
imports): the live nodes never load numba.

Matrix products are written as loops in the association order of the numpy expressions they mirror
(``(A B) C``), so results agree with numpy to float rounding (BLAS sums in another order).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from suspension_analysis._jit import kernel
from suspension_analysis.fusion import attitude

F64 = npt.NDArray[np.float64]

# Indexes of the counters array (the fields of nav_model.FilterCounters).
POS_ACCEPTED, POS_REJECTED, VEL_ACCEPTED, VEL_REJECTED, TOO_LATE, FORCED, CONSECUTIVE = range(7)


@kernel
def _mm(a: F64, b: F64, out: F64) -> None:
    """``out = a @ b`` (2-D)."""
    n, m = a.shape
    p = b.shape[1]
    for i in range(n):
        for j in range(p):
            out[i, j] = 0.0
        for k in range(m):
            aik = a[i, k]
            for j in range(p):
                out[i, j] += aik * b[k, j]


@kernel
def _mm_bt(a: F64, b: F64, out: F64) -> None:
    """``out = a @ b.T`` (2-D): ``b`` transposed first, so that the inner loop runs along rows (the
    sums are taken in the same order as a dot product of ``a``'s rows with ``b``'s)."""
    _mm(a, np.ascontiguousarray(b.T), out)


@kernel
def _gate(d2: float, is_pos: bool, counters: npt.NDArray[np.int64], gate_chi2: float, max_rejections: int) -> bool:
    """:func:`nav_model.gate` on the counters array."""
    accept = d2 <= gate_chi2
    if not accept and counters[CONSECUTIVE] >= max_rejections and np.isfinite(d2):
        accept = True
        counters[FORCED] += 1
    counters[CONSECUTIVE] = 0 if accept else counters[CONSECUTIVE] + 1
    if is_pos:
        counters[POS_ACCEPTED if accept else POS_REJECTED] += 1
    else:
        counters[VEL_ACCEPTED if accept else VEL_REJECTED] += 1
    return accept


@kernel
def knot_filter(
    x0: F64,
    p0: F64,
    phi: F64,
    bu: F64,
    q: F64,
    bounds: npt.NDArray[np.int64],
    is_pos: npt.NDArray[np.bool_],
    h: F64,
    z: F64,
    r: F64,
    gate_chi2: float,
    max_rejections: int,
    counters: npt.NDArray[np.int64],
) -> tuple[F64, F64, F64, F64, npt.NDArray[np.bool_]]:
    """The forward filter over K knots (:func:`kalman.filter_knots_python`): predict with ``phi``, ``bu``,
    ``q`` ((K-1, 15, 15), (K-1, 15), (K-1, 15, 15)), then the measurements ``bounds[i]:bounds[i + 1]``
    of knot i (H ``h`` (M, 3, 15), ``z`` (M, 3), R ``r`` (M, 3, 3)), each gated and applied as
    :func:`nav_model.apply_measurement`::

        x <- Phi x + Bu,  P <- (Phi P) Phi^T + Q
        y = z - H x,  S = H (P H^T) + R,  d2 = y^T S^-1 y (S^-1 by the adjugate of the symmetrised S)
        K = (P H^T) S^-1,  x <- x + K y,  P <- ((I - K H) P) (I - K H)^T + (K R) K^T

    ``counters`` (7,) int64 is updated in place (:data:`POS_ACCEPTED` ...). Returns the priors and
    posteriors at the knots ((K, 15), (K, 15, 15) each; entry 0 the initial state) and the decisions (M,).
    Compiled because the Python loop makes ~30 numpy calls per epoch on 15x15 matrices: 1.18 CPU s
    for the 36 000 epochs of an hour, 0.40 s here (the Joseph updates' products).
    """
    nk = bounds.size - 1
    n = x0.size
    xs_p = np.empty((nk, n))
    ps_p = np.empty((nk, n, n))
    xs = np.empty((nk, n))
    ps = np.empty((nk, n, n))
    accepted = np.zeros(z.shape[0], np.bool_)
    x = x0.copy()
    p = p0.copy()
    xs_p[0] = x
    ps_p[0] = p
    xs[0] = x
    ps[0] = p
    tmp = np.empty((n, n))
    pht = np.empty((n, 3))
    s = np.empty((3, 3))
    k_gain = np.empty((n, 3))
    ikh = np.empty((n, n))
    kr = np.empty((n, 3))
    krk = np.empty((n, n))
    for i in range(1, nk):
        ph = phi[i - 1]
        xn = np.empty(n)
        for a in range(n):
            acc = 0.0
            for b in range(n):
                acc += ph[a, b] * x[b]
            xn[a] = acc + bu[i - 1, a]
        x = xn
        _mm(ph, p, tmp)
        p = np.empty((n, n))
        _mm_bt(tmp, ph, p)
        p += q[i - 1]
        xs_p[i] = x
        ps_p[i] = p
        for j in range(bounds[i], bounds[i + 1]):
            hj = h[j]
            _mm_bt(p, hj, pht)
            y = np.empty(3)
            for a in range(3):
                acc = 0.0
                for b in range(n):
                    acc += hj[a, b] * x[b]
                y[a] = z[j, a] - acc
            _mm(hj, pht, s)
            s += r[j]
            # nav_model.inv3_sym
            sa, sb, sc = s[0, 0], 0.5 * (s[0, 1] + s[1, 0]), 0.5 * (s[0, 2] + s[2, 0])
            sd, se, sf = s[1, 1], 0.5 * (s[1, 2] + s[2, 1]), s[2, 2]
            c00, c01, c02 = sd * sf - se * se, sc * se - sb * sf, sb * se - sc * sd
            det = sa * c00 + sb * c01 + sc * c02
            if not det > 0.0:
                _gate(np.inf, is_pos[j], counters, gate_chi2, max_rejections)
                continue
            rd = 1.0 / det
            i00, i01, i02 = c00 * rd, c01 * rd, c02 * rd
            i11, i12, i22 = (sa * sf - sc * sc) * rd, (sb * sc - sa * se) * rd, (sa * sd - sb * sb) * rd
            y0, y1, y2 = y[0], y[1], y[2]
            d2 = i00 * y0 * y0 + i11 * y1 * y1 + i22 * y2 * y2 + 2.0 * (i01 * y0 * y1 + i02 * y0 * y2 + i12 * y1 * y2)
            if not _gate(d2 if d2 == d2 else np.inf, is_pos[j], counters, gate_chi2, max_rejections):
                continue
            accepted[j] = True
            for a in range(n):
                p0a, p1a, p2a = pht[a, 0], pht[a, 1], pht[a, 2]
                k_gain[a, 0] = p0a * i00 + p1a * i01 + p2a * i02
                k_gain[a, 1] = p0a * i01 + p1a * i11 + p2a * i12
                k_gain[a, 2] = p0a * i02 + p1a * i12 + p2a * i22
            _mm(k_gain, hj, ikh)
            for a in range(n):
                for b in range(n):
                    ikh[a, b] = (1.0 if a == b else 0.0) - ikh[a, b]
            xn = np.empty(n)
            for a in range(n):
                xn[a] = x[a] + (k_gain[a, 0] * y0 + k_gain[a, 1] * y1 + k_gain[a, 2] * y2)
            x = xn
            _mm(ikh, p, tmp)
            p = np.empty((n, n))
            _mm_bt(tmp, ikh, p)
            _mm(k_gain, r[j], kr)
            _mm_bt(kr, k_gain, krk)
            p += krk
        xs[i] = x
        ps[i] = p
    return xs_p, ps_p, xs, ps, accepted


@kernel
def rts_recursion(x: F64, p: F64, x_prior: F64, p_prior: F64, c: F64, ct: F64) -> tuple[F64, F64]:
    """The backward pass of :func:`kalman.rts_smooth_adjoint` over N epochs, given the gains ``c``
    (N-1, n, n) and their transposes ``ct``::

        x^s_k = x_k + C_k (x^s_{k+1} - x_{k+1|k}),   P^s_k = P_k + (C_k (P^s_{k+1} - P_{k+1|k})) C_k^T

    Returns the smoothed states (N, n) and covariances (N, n, n) (not symmetrised). Compiled because
    the Python loop is four numpy calls per epoch: 0.25 s for 36 000 epochs, 0.11 s here."""
    nk, n = x.shape
    xs = np.empty((nk, n))
    ps = np.empty((nk, n, n))
    xs[nk - 1] = x[nk - 1]
    ps[nk - 1] = p[nk - 1]
    dx = np.empty(n)
    dp = np.empty((n, n))
    tmp = np.empty((n, n))
    out = np.empty((n, n))
    for k in range(nk - 2, -1, -1):
        ck = c[k]
        for a in range(n):
            dx[a] = xs[k + 1, a] - x_prior[k + 1, a]
        for a in range(n):
            acc = 0.0
            for b in range(n):
                acc += ck[a, b] * dx[b]
            xs[k, a] = x[k, a] + acc
        for a in range(n):
            for b in range(n):
                dp[a, b] = ps[k + 1, a, b] - p_prior[k + 1, a, b]
        _mm(ck, dp, tmp)
        _mm(tmp, ct[k], out)
        for a in range(n):
            for b in range(n):
                ps[k, a, b] = p[k, a, b] + out[a, b]
    return xs, ps


attitude_block_loop = kernel(attitude.block_loop)
""":func:`attitude.block_loop` compiled: ~2.6 us of Python floats a block interpreted (72 000 blocks a pass
on a one-hour session, three passes: ~0.6 s a session) against ~0.1 us."""
