"""The live navigation Kalman filter: the model of :mod:`nav_model`, one step per IMU sample, with rewind.

:class:`LiveNavigationFilter` keeps state, covariance and a ring of the last ``history_s`` of steps
(F, Q, input, posterior, measurements) in preallocated arrays, so that a GPS measurement older than
the newest step (latency, late arrival) rewinds to its step and re-runs the later ones exactly, with
their earlier measurements (the accepted ones re-applied, no gating). Every equation is a call into
:mod:`nav_model` (:func:`~nav_model.transition`, :func:`~nav_model.process_noise`,
:func:`~nav_model.measurement_matrix`, :func:`~nav_model.apply_measurement`), the calls the offline
filter (:func:`kalman.filter_knots`) makes too; test_fusion_nav_equivalence pins both equal to
filterpy's ``KalmanFilter`` stepped per IMU sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from suspension_analysis.fusion.errors import FusionError
from suspension_analysis.fusion.nav_model import (
    DIM_X,
    FilterConfig,
    FilterCounters,
    Measurement,
    apply_measurement,
    clean_measurement_cov,
    control_input,
    coupling,
    gps_bias_decay,
    initial_covariance,
    measurement_matrix,
    position_default_cov,
    process_noise,
    transition,
    velocity_default_cov,
)

FloatArray = NDArray[np.float64]

_EYE = np.eye(DIM_X)


class LiveNavigationFilter:
    """Navigation filter for one call per IMU sample (1 kHz): :meth:`predict` per sample,
    :meth:`update_position` / :meth:`update_velocity` per GPS message.

    A measurement is applied at the first step at or after its time: held until that step is
    predicted, applied in place when it belongs to the newest step, else the filter rewinds to its
    step and re-runs the later ones (or hands it to :attr:`on_late`). Q and the receiver error's
    decay are cached per step length and config.

    Attributes:
        config: the noise model and gates.
        initialised: :meth:`initialise` has been called.
        t: stamp of the newest step, s.
        counters: what the gate did (:class:`nav_model.FilterCounters`).
        on_late: called with a measurement older than the newest step instead of the rewind here;
            returns True when it handled it (the fusion re-runs its attitude filter too), False to
            rewind here.
    """

    def __init__(self, config: FilterConfig | None = None, capacity: int = 2048) -> None:
        self.config = config or FilterConfig()
        self.initialised = False
        self.t = math.nan
        self.counters = FilterCounters()
        self._x = np.zeros(DIM_X)
        self._p = np.zeros((DIM_X, DIM_X))
        self._pending: list[Measurement] = []
        self.on_late: Callable[[Measurement], bool] | None = None
        self._alloc(capacity)
        self._q_key: tuple[int, int] | None = None
        self._q = np.zeros((DIM_X, DIM_X))
        self._decay = 1.0

    def _alloc(self, n: int) -> None:
        self._cap = n
        self._ht = np.zeros(n)
        self._hf = np.zeros((n, DIM_X, DIM_X))
        self._hq = np.zeros((n, DIM_X, DIM_X))
        self._hb = np.zeros((n, DIM_X))
        self._hx = np.zeros((n, DIM_X))
        self._hp = np.zeros((n, DIM_X, DIM_X))
        self._hm: list[list[Measurement]] = [[] for _ in range(n)]
        self._head = 0  # ring index of the oldest step
        self._len = 0

    def _grow(self) -> None:
        """Double the ring (a higher IMU rate than planned for): copy the steps in order."""
        idx = (self._head + np.arange(self._len)) % self._cap
        old = (self._ht[idx], self._hf[idx], self._hq[idx], self._hb[idx], self._hx[idx], self._hp[idx])
        meas = [self._hm[i] for i in idx.tolist()]
        n = self._len
        self._alloc(2 * self._cap)
        self._ht[:n], self._hf[:n], self._hq[:n], self._hb[:n], self._hx[:n], self._hp[:n] = old
        self._hm[:n] = meas
        self._len = n

    def _slot(self, k: int) -> int:
        """Ring index of history step ``k`` (0 = oldest, -1 = newest)."""
        return (self._head + (k % self._len)) % self._cap

    def _push(self, t: float) -> int:
        if self._len == self._cap:
            self._grow()
        i = (self._head + self._len) % self._cap
        self._len += 1
        self._ht[i] = t
        self._hm[i] = []
        return i

    # ------------------------------------------------------------------ state
    @property
    def x(self) -> FloatArray:
        """Current state (15,) (a copy): p (m), v (m/s) ENU, accelerometer bias (m/s^2) body,
        attitude error (rad), receiver position error (m) ENU."""
        return self._x.copy()

    @property
    def P(self) -> FloatArray:  # noqa: N802 - the usual name of the covariance
        """Current covariance (15, 15) (a copy)."""
        return self._p.copy()

    @property
    def history_length(self) -> int:
        """Number of steps in the rewind history (the oldest one is the rewind base)."""
        return self._len

    def initialise(
        self,
        t: float,
        position_m: FloatArray,
        velocity_mps: FloatArray | None = None,
        position_cov: FloatArray | None = None,
        velocity_cov: FloatArray | None = None,
    ) -> None:
        """Start at ``t`` s from a position (3,) m ENU and optionally a velocity (3,) m/s, with their
        covariances (3, 3) or the configured initial sigmas (:func:`nav_model.initial_covariance`)."""
        self._x[:] = 0.0
        self._x[0:3] = position_m
        if velocity_mps is not None:
            self._x[3:6] = velocity_mps
        self._p[:] = initial_covariance(self.config, position_cov, velocity_cov)
        self.t = float(t)
        self.initialised = True
        self._pending = []
        self._head = self._len = 0
        i = self._push(self.t)
        self._hf[i] = _EYE
        self._hq[i] = 0.0
        self._hb[i] = 0.0
        self._hx[i] = self._x
        self._hp[i] = self._p

    def shift_state(self, start: int, delta: FloatArray) -> None:
        """Add ``delta`` to components ``start:`` of the state now and in the whole rewind history."""
        d = np.asarray(delta, dtype=np.float64).reshape(-1)
        sl = slice(start, start + d.size)
        self._x[sl] += d
        if self._len == self._cap:
            self._hx[:, sl] += d
        else:
            idx = (self._head + np.arange(self._len)) % self._cap
            self._hx[idx, sl] += d

    def zero_attitude_error(self) -> None:
        """Zero ``eps`` in the state and in the newest step of the history (the attitude it describes
        has been corrected by it), leaving the older steps as they were: the caller rewinds its
        attitude with them."""
        self._x[9:12] = 0.0
        self._hx[self._slot(-1), 9:12] = 0.0

    # --------------------------------------------------------------- predict
    def _process_noise(self, dt: float, config: FilterConfig) -> FloatArray:
        """Q of a step of ``dt`` s (:func:`nav_model.process_noise`); sets the decay of beta with it.

        Cached per step length to the nanosecond: the steps of a regular IMU are one length, but ``dt``
        is a difference of float seconds and varies in its last bits from step to step, so an exact key
        recomputed Q (~16 us) on about two steps in three. Q and the decay are smooth in ``dt``: a step
        within 0.5 ns of the cached one changes them by < 1e-9 relative (a 1 ms step)."""
        key = (round(dt * 1e9), id(config))
        if key != self._q_key:
            self._q = process_noise(dt, config)
            self._decay = float(gps_bias_decay(dt, config))
            self._q_key = key
        return self._q

    def predict(
        self,
        t: float,
        accel_enu_mps2: FloatArray,
        rot_body_to_enu: FloatArray,
        config: FilterConfig | None = None,
        gravity_mps2: float = 9.80665,
    ) -> None:
        """Propagate to IMU stamp ``t`` s with the mean ENU acceleration (3,) m/s^2 over the step and the
        attitude (3, 3) body -> ENU at its end; ``config`` selects the process noise (default: the
        filter's), ``gravity_mps2`` turns the acceleration back into the specific force of the
        attitude-error coupling. Applies the pending measurements that fall at or before ``t``."""
        if not self.initialised:
            raise FusionError("LiveNavigationFilter.predict called before initialise")
        dt = float(t) - self.t
        if not dt > 0.0:
            raise FusionError(f"LiveNavigationFilter.predict: non-increasing time {t} after {self.t}")
        i = self._push(float(t))
        a = np.asarray(accel_enu_mps2, dtype=np.float64)
        f_enu = a.copy()
        f_enu[2] += gravity_mps2
        self._hq[i] = self._process_noise(dt, config or self.config)
        transition(dt, coupling(rot_body_to_enu, f_enu), self._decay, out=self._hf[i])
        control_input(dt, a, out=self._hb[i])
        self.t = float(t)
        self._propagate(i)
        if self._pending:
            due = [m for m in self._pending if m.t_m <= self.t]
            self._pending = [m for m in self._pending if m.t_m > self.t]
            for m in due:
                self._apply(i, m)
        self._hx[i] = self._x
        self._hp[i] = self._p
        lim = self.t - self.config.history_s
        while self._len > 2 and self._ht[self._slot(1)] < lim:
            self._head = (self._head + 1) % self._cap
            self._len -= 1

    def _propagate(self, i: int) -> None:
        f = self._hf[i]
        self._x = f @ self._x + self._hb[i]
        self._p = f @ self._p @ f.T + self._hq[i]

    # ---------------------------------------------------------------- update
    def _apply(self, i: int, m: Measurement, replay: bool = False) -> bool:
        """Gate (unless a replay) and apply ``m`` at history slot ``i``; remembered there for replays."""
        if replay and not m.accepted:
            return False
        is_pos = m.kind == "pos"
        h = measurement_matrix(is_pos, m.t_m - float(self._ht[i]))
        self._x, self._p, accepted = apply_measurement(
            self._x, self._p, h, m.z, m.cov, is_pos, self.counters, self.config, m.accepted if replay else None
        )
        if not replay:
            m.accepted = accepted
            self._hm[i].append(m)
        return accepted

    def _submit(self, m: Measurement) -> None:
        if not self.initialised:
            raise FusionError("LiveNavigationFilter: measurement before initialise")
        if m.t_m > self.t:
            self._pending.append(m)
            return
        if self._len < 2 or m.t_m <= self._ht[self._slot(0)]:
            self.counters.too_late += 1
            return
        last = self._slot(-1)
        if m.t_m > self._ht[self._slot(-2)]:
            self._apply(last, m)
            self._hx[last], self._hp[last] = self._x, self._p
            return
        if self.on_late is not None and self.on_late(m):
            return
        # Late: rewind to the first step at or after t_m and re-run the later ones.
        k = self._first_step_at(m.t_m)
        prev = self._slot(k - 1)
        self._x, self._p = self._hx[prev].copy(), self._hp[prev].copy()
        for j in range(k, self._len):
            i = self._slot(j)
            self._propagate(i)
            for old in self._hm[i]:
                self._apply(i, old, replay=True)
            if j == k:
                self._apply(i, m)
            self._hx[i], self._hp[i] = self._x, self._p

    def _first_step_at(self, t_m: float) -> int:
        """History index of the first step at or after ``t_m`` (>= 1; ``t_m`` is inside the history)."""
        k = self._len - 2
        while k > 0 and self._ht[self._slot(k - 1)] >= t_m:
            k -= 1
        return k

    def steps_after(self, t_m: float) -> int:
        """Number of steps a measurement at ``t_m`` s would re-run (0: it applies to the last step, or it
        is pending or too old)."""
        if not self.initialised or t_m > self.t or self._len < 2 or t_m <= self._ht[self._slot(0)]:
            return 0
        if t_m > self._ht[self._slot(-2)]:
            return 0
        return self._len - self._first_step_at(t_m)

    def truncate(self, n: int) -> list[list[Measurement]]:
        """Drop the last ``n`` steps (0 < n < history length): state, covariance and time back to the
        step before them. Returns their measurements, oldest step first, to be re-attached with
        :meth:`reattach` when the caller re-runs those steps with :meth:`predict`."""
        if not 0 < n < self._len:
            raise FusionError(f"LiveNavigationFilter.truncate: {n} steps of {self._len}")
        k = self._len - n
        dropped = [self._hm[self._slot(j)] for j in range(k, self._len)]
        prev = self._slot(k - 1)
        self._x, self._p = self._hx[prev].copy(), self._hp[prev].copy()
        self.t = float(self._ht[prev])
        self._len = k
        return dropped

    def reattach(self, measurements: list[Measurement], new: list[Measurement]) -> None:
        """Re-apply, at the last step, measurements of a re-run step (the accepted ones, no gating:
        as the rewind above), then gate and apply the ``new`` ones."""
        i = self._slot(-1)
        for m in measurements:
            self._apply(i, m, replay=True)
            self._hm[i].append(m)
        for m in new:
            self._apply(i, m)
        self._hx[i], self._hp[i] = self._x, self._p

    def update_position(self, t_meas: float, position_m: FloatArray, cov_m2: FloatArray | None = None) -> Measurement:
        """GPS position (3,) m ENU of the body origin at ``t_meas`` s; ``cov_m2`` (3, 3) or ``None``
        (the configured default). Returns the measurement (its ``accepted`` set once applied)."""
        c = self.config
        m = Measurement(
            "pos",
            float(t_meas),
            np.asarray(position_m, np.float64).reshape(3),
            clean_measurement_cov(cov_m2, position_default_cov(c), c.min_sigma_m),
        )
        self._submit(m)
        return m

    def update_velocity(self, t_meas: float, velocity_mps: FloatArray, cov: FloatArray | None = None) -> Measurement:
        """GPS velocity (3,) m/s ENU of the body origin at ``t_meas`` s; ``cov`` (3, 3) or ``None``."""
        c = self.config
        m = Measurement(
            "vel",
            float(t_meas),
            np.asarray(velocity_mps, np.float64).reshape(3),
            clean_measurement_cov(cov, velocity_default_cov(c), c.min_vel_sigma_mps),
        )
        self._submit(m)
        return m
