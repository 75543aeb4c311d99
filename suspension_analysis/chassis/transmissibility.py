"""Suspension transmissibility per corner and damper velocity histograms.

Transmissibility is the ratio of chassis-corner motion to wheel (road) motion against frequency. The
wheel's vertical displacement is the chassis corner's plus the wheel travel (travel is bump positive:
the wheel moves up towards the chassis), ``z_w = z_c + x_w``. Displacement and acceleration give the
same ratio (both are the displacement spectra times ``-(2 pi f)^2``), so callers may pass accelerations
and avoid the drift of double integration.

What the fitted natural frequency is: with the wheel as the input the tyre is not in the path, so the
resonance is the sprung body on its springs and anti-roll bars relative to the wheels (:class:`SprungBody`),
not the vehicle file's ride frequency (body on springs and tyres in series, relative to the road:
:meth:`~suspension_analysis.chassis.vehicle.Vehicle.ride_frequency_hz`). The body's heave, pitch and roll
modes on the wheels all show at a corner, in the mix the road excites: one corner's single-input H1 is
``sum_j H_ij S_{w_i w_j} / S_{w_i w_i}`` of the body's (4, 4) frequency response ``H`` and the wheels'
cross-spectra. :func:`transmissibilities` given the body computes that expected curve from the vehicle file
and the measured wheel motions and fits it the same way, so the measured and the expected natural
frequency are the same quantity.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64, as_array, same_length
from suspension_analysis.chassis.model_errors import ChassisModelError
from suspension_analysis.chassis.vehicle import Vehicle


@dataclass
class Transmissibility:
    """H1 estimate and what is read off it.

    Attributes:
        frequency_hz: (F,) frequencies, Hz.
        magnitude: (F,) ``|S_xy / S_xx|``, dimensionless. coherence: (F,) 0..1.
        natural_frequency_hz: fitted undamped natural frequency, Hz (NaN when no coherent peak).
        damping_ratio: fitted damping ratio (NaN likewise).
        peak_frequency_hz: frequency of the highest coherent ``|H1|``, Hz (the resonance read off the
            curve, without a model); peak_magnitude: that ``|H1|``.
        expected_magnitude: (F,) the H1 the vehicle file's :class:`SprungBody` gives for the measured wheel
            motions (empty when not computed); expected_natural_frequency_hz, expected_damping_ratio: its
            fit, the same as the measured curve's (NaN when not computed).
    """

    frequency_hz: F64
    magnitude: F64
    coherence: F64
    natural_frequency_hz: float
    damping_ratio: float
    peak_frequency_hz: float = float("nan")
    peak_magnitude: float = float("nan")
    expected_magnitude: F64 = field(default_factory=lambda: np.zeros(0))
    expected_natural_frequency_hz: float = float("nan")
    expected_damping_ratio: float = float("nan")


@dataclass(frozen=True)
class SprungBody:
    """The sprung body (heave, roll, pitch) on the suspension with the four wheels as its base.

    Coordinates ``q = [z, phi, theta]`` (heave up at the CoG, m; roll ISO, left side up > 0; pitch ISO,
    nose down > 0, rad); the body's height at corner i is ``z_c,i = J_i q`` with ``J_i = [1, y_i, -x_i]``.
    With suspension compression ``d = z_w - J q`` (bump > 0)::

        M q'' = J^T (K d + C d')    =>    Z_c = J (-w^2 M + i w J^T C J + J^T K J)^-1 J^T (K + i w C) Z_w

    Attributes:
        mass: (3, 3) ``diag(m_sprung, Ixx_sprung, Iyy_sprung)``, kg and kg m^2. j: (4, 3) ``J``, m.
        stiffness: (4, 4) ``K``: wheel rates on the diagonal plus each axle's anti-roll bar, N/m.
        damping: (4, 4) ``C``: the wheel dampings on the diagonal, N s/m.
    """

    mass: F64
    j: F64
    stiffness: F64
    damping: F64

    def response(self, f_hz: npt.ArrayLike) -> npt.NDArray[np.complex128]:
        """(F, 4, 4) complex ``H(f)``: chassis-corner motion per wheel motion (row: corner, column: wheel)."""
        f = np.atleast_1d(np.asarray(f_hz, np.float64))
        w = 2.0 * np.pi * f[:, None, None]
        jt = self.j.T
        a = -(w**2) * self.mass + 1j * w * (jt @ self.damping @ self.j) + jt @ self.stiffness @ self.j
        b = jt @ (self.stiffness + 1j * w * self.damping)  # (F, 3, 4)
        return np.asarray(self.j @ np.linalg.solve(a, b), np.complex128)

    def mode_frequencies_hz(self) -> F64:
        """(3,) undamped natural frequencies of the body on its springs with the wheels held, Hz, increasing
        (a mix of heave and pitch, and roll)."""
        from scipy.linalg import eigh  # imported here: keeps the live nodes' start-up short

        w2 = eigh(self.j.T @ self.stiffness @ self.j, self.mass, eigvals_only=True)
        return np.asarray(np.sqrt(np.maximum(w2, 0.0)) / (2.0 * np.pi), np.float64)


def sprung_inertia_kgm2(vehicle: Vehicle) -> tuple[float, float]:
    """(Ixx, Iyy) of the sprung body about the CoG, kg m^2: the whole car's less the unsprung masses'
    parallel-axis terms (wheel centres at the corner x, y and the loaded-radius height)."""
    c = vehicle.geometry.corners_m
    mu = vehicle.mass.unsprung_corner_kg()
    zc = np.repeat(vehicle.tyres.loaded_radius_m, 2) - vehicle.geometry.cog_height_m
    ixx = vehicle.mass.inertia_kgm2[0, 0] - float(np.sum(mu * (c[:, 1] ** 2 + zc**2)))
    iyy = vehicle.mass.inertia_kgm2[1, 1] - float(np.sum(mu * (c[:, 0] ** 2 + zc**2)))
    return ixx, iyy


def sprung_body(vehicle: Vehicle) -> SprungBody:
    """The :class:`SprungBody` of a vehicle file: corner positions, wheel rates, anti-roll bars (from the
    roll stiffness less the springs'), wheel dampings, sprung mass and inertia."""
    c = vehicle.geometry.corners_m
    j = np.column_stack([np.ones(4), c[:, 1], -c[:, 0]])
    k = np.diag(vehicle.suspension.wheel_rate_n_per_m.astype(np.float64))
    bar = vehicle.anti_roll_bar_rate_n_per_m()
    for axle, (left, right) in enumerate(((0, 1), (2, 3))):
        # a bar resists left-minus-right travel: k_bar (x_l - x_r) on the left, the opposite on the right
        k[np.ix_([left, right], [left, right])] += bar[axle] * np.array([[1.0, -1.0], [-1.0, 1.0]])
    ixx, iyy = sprung_inertia_kgm2(vehicle)
    mass = np.diag([vehicle.mass.sprung_total_kg, ixx, iyy])
    return SprungBody(mass, j, k, np.diag(vehicle.suspension.damping_n_s_per_m.astype(np.float64)))


def base_excitation_magnitude(f_hz: F64, fn_hz: float, zeta: float) -> F64:
    """|T| of a base-excited single-degree-of-freedom system: sqrt((1+(2zr)^2)/((1-r^2)^2+(2zr)^2))."""
    r = np.asarray(f_hz, np.float64) / fn_hz
    num = 1.0 + np.square(2.0 * zeta * r)
    return np.asarray(np.sqrt(num / (np.square(1.0 - r * r) + np.square(2.0 * zeta * r))))


def transmissibility(
    fs_hz: float,
    wheel_motion: npt.ArrayLike,
    chassis_motion: npt.ArrayLike,
    segment_s: float = 4.0,
    band_hz: tuple[float, float] = (1.0, 15.0),
    coherence_min: float = 0.6,
) -> Transmissibility:
    """H1 transmissibility from wheel to chassis motion, with coherence and a fitted SDOF model.

    ``H1 = S_xy / S_xx`` (Welch averages, Hann windows of ``segment_s``) is unbiased by noise on the
    output. ``fn`` and ``zeta`` come from a least-squares fit of :func:`base_excitation_magnitude` to
    ``|H1|`` around its first resonance (the lowest peak nearly as high as the highest,
    :func:`_first_resonance_hz`; 0.5 to 1.6 times its frequency) where the coherence is at least
    ``coherence_min``, weighted by coherence: a fit uses the whole peak, more robust than the half-power
    bandwidth of a noisy spectrum.

    Args:
        fs_hz: sample rate, Hz.
        wheel_motion: (N,) wheel vertical displacement or acceleration (input).
        chassis_motion: (N,) chassis corner vertical displacement or acceleration (output), same kind.
        segment_s: Welch segment length, s. band_hz: band to fit in, Hz. coherence_min: 0..1.
    """
    x = as_array("wheel_motion", wheel_motion, (None,))
    y = as_array("chassis_motion", chassis_motion, (None,))
    same_length(wheel_motion=x, chassis_motion=y)
    return transmissibilities(fs_hz, x[:, None], y[:, None], segment_s, band_hz, coherence_min)[0]


def transmissibilities(
    fs_hz: float,
    wheel_motion: npt.ArrayLike,
    chassis_motion: npt.ArrayLike,
    segment_s: float = 4.0,
    band_hz: tuple[float, float] = (1.0, 15.0),
    coherence_min: float = 0.6,
    body: SprungBody | None = None,
) -> list[Transmissibility]:
    """:func:`transmissibility` of K channels at once: (N, K) wheel and chassis motions, one result per
    column. The spectra of all channels come from one :func:`scipy.signal.csd` call (``S_xx``, ``S_yy``
    and ``S_xy`` stacked; ``welch`` and ``coherence`` are that same estimate, ``coherence`` =
    ``|S_xy|^2 / (S_xx S_yy)``), instead of five calls per channel.

    With ``body`` (K = 4, the corners in the fixed order, every sample finite) each result also carries
    the expected curve of that body for the measured wheel motions and its fit (module docstring): from the
    wheels' (4, 4) cross-spectral matrix ``S_ww``, ``H1_i = sum_j H_ij S_{w_i w_j} / S_{w_i w_i}``, fitted
    over the measured coherence as the measured curve is.

    Raises:
        ChassisModelError: a channel with fewer than 64 samples finite in both signals.
    """
    x = as_array("wheel_motion", wheel_motion, (None, None))
    y = as_array("chassis_motion", chassis_motion, (None, x.shape[1]))
    same_length(wheel_motion=x, chassis_motion=y)
    ok = np.isfinite(x) & np.isfinite(y)
    short = np.flatnonzero(ok.sum(axis=0) < 64)
    if short.size:
        which = "" if x.shape[1] == 1 else f" (channel {', '.join(str(k) for k in short)})"
        raise ChassisModelError(f"transmissibility needs at least 64 finite samples{which}")
    if ok.all():
        groups = [list(range(x.shape[1]))]
    else:  # channels with different gaps have different lengths: one csd call each
        groups = [[k] for k in range(x.shape[1])]
    out: list[Transmissibility] = []
    for g in groups:
        xs = [x[ok[:, k], k] for k in g]
        ys = [y[ok[:, k], k] for k in g]
        xg = np.stack([v - v.mean() for v in xs])
        yg = np.stack([v - v.mean() for v in ys])
        nper = int(min(max(64, round(segment_s * fs_hz)), xg.shape[1]))
        f, sxx, syy, sxy = welch_spectra(xg, yg, fs_hz, nper)
        m = len(g)
        with np.errstate(invalid="ignore", divide="ignore"):
            coh = np.abs(sxy) ** 2 / sxx / syy
            mag = np.abs(sxy) / sxx
        out.extend(_fit(f, mag[j], coh[j], band_hz, coherence_min) for j in range(m))
    if body is not None and x.shape[1] == 4 and ok.all():
        nper = int(min(max(64, round(segment_s * fs_hz)), x.shape[0]))
        f, spec = _segment_spectra(x, fs_hz, nper)
        _add_expected(out, f, spec, body, band_hz, coherence_min)
    return out


def corner_transmissibilities(
    fs_hz: float,
    chassis_accel_mps2: npt.ArrayLike,
    wheel_travel_m: npt.ArrayLike,
    omega_rps: npt.ArrayLike | None = None,
    corners_m: npt.ArrayLike | None = None,
    segment_s: float = 4.0,
    band_hz: tuple[float, float] = (1.0, 15.0),
    coherence_min: float = 0.6,
    body: SprungBody | None = None,
) -> list[Transmissibility]:
    """:func:`transmissibilities` of the four corners from what a car logs: the chassis corners' vertical
    acceleration and the wheel travel (bump positive), the wheel's acceleration formed in the frequency
    domain, ``W = A_c - (2 pi f)^2 X_w`` (``z_w = z_c + x_w``).

    With ``omega_rps`` and ``corners_m`` the corner acceleration's angular-acceleration term
    ``(alpha x r)_z = alpha_x y - alpha_y x`` is added in the frequency domain too (``alpha = i w Omega``),
    and ``chassis_accel_mps2`` is the rest (``f_z + (omega x (omega x r))_z``): a gyro differentiated in
    the time domain is a low-pass (a 3-point derivative at 50 Hz keeps 0.53 of it at 14.5 Hz), which
    would take the roll and pitch motion out of the chassis corners above their resonance.

    Differentiating the travel in the time domain instead (central differences, twice) scales it by
    ``(sin(w T) / (w T))^2``: at a 50 Hz log 0.76 at 7 Hz and 0.28 at 14.5 Hz, which lifts ``|H1|`` above
    the body's resonance and moves its fitted natural frequency up by 1-2 Hz. The spectral derivative of
    each Hann-windowed segment is exact for the travel's harmonics up to Nyquist (the window's own
    slope adds terms of relative size ``(1 / (segment_s f))^2``, under 7 % from 1 Hz with 4 s segments).

    Args:
        fs_hz: sample rate, Hz. chassis_accel_mps2: (N, 4) vertical acceleration of the chassis corners
            (without the angular-acceleration term when ``omega_rps`` is given), m/s^2 (a constant offset
            such as gravity is removed per segment). wheel_travel_m: (N, 4), m.
        omega_rps: optional (N, 3) body rates, rad/s. corners_m: (4, 3) CoG-to-corner vectors, m, body axes.
        segment_s, band_hz, coherence_min, body: as :func:`transmissibilities`.

    Raises:
        ChassisModelError: fewer than 64 samples finite in every input.
    """
    a = as_array("chassis_accel_mps2", chassis_accel_mps2, (None, 4))
    x = as_array("wheel_travel_m", wheel_travel_m, (None, 4))
    same_length(chassis_accel_mps2=a, wheel_travel_m=x)
    ok = np.all(np.isfinite(a) & np.isfinite(x), axis=1)
    rates = None
    if omega_rps is not None:
        if corners_m is None:
            raise ChassisModelError("corner_transmissibilities: omega_rps needs corners_m")
        w = as_array("omega_rps", omega_rps, (a.shape[0], 3))
        r = as_array("corners_m", corners_m, (4, 3))
        # (alpha x r)_z = alpha_x y - alpha_y x per corner: the rate combination whose derivative it is
        rates = w[:, 0, None] * r[None, :, 1] - w[:, 1, None] * r[None, :, 0]
        ok &= np.all(np.isfinite(rates), axis=1)
    if ok.sum() < 64:
        raise ChassisModelError("transmissibility needs at least 64 samples finite at every corner")
    a, x = a[ok], x[ok]
    nper = int(min(max(64, round(segment_s * fs_hz)), a.shape[0]))
    f, spec_a = _segment_spectra(a, fs_hz, nper)
    # The (segments, 4, F) spectra (~50 MB each for an hour at 200 Hz) are combined in place: one
    # temporary fewer per operation at the chassis stage's peak memory.
    if rates is not None:
        spec_r = _segment_spectra(rates[ok], fs_hz, nper)[1]
        spec_r *= 2j * np.pi * f
        spec_a += spec_r
        del spec_r
    _, spec_x = _segment_spectra(x, fs_hz, nper)
    spec_x *= np.square(2.0 * np.pi * f)
    spec_w = np.subtract(spec_a, spec_x, out=spec_x)  # (segments, 4, F): wheel acceleration
    # auto and cross spectra (their common density scale cancels in the ratio and the coherence)
    sww = np.mean(np.abs(spec_w) ** 2, axis=0)  # (4, F)
    scc = np.mean(np.abs(spec_a) ** 2, axis=0)
    swc = np.mean(np.conj(spec_w) * spec_a, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        coh = np.abs(swc) ** 2 / sww / scc
        mag = np.abs(swc) / sww
    out = [_fit(f, mag[k], coh[k], band_hz, coherence_min) for k in range(4)]
    if body is not None:
        _add_expected(out, f, spec_w, body, band_hz, coherence_min)
    return out


def _segment_spectra(v: F64, fs_hz: float, nperseg: int) -> tuple[F64, npt.NDArray[np.complex128]]:
    """(F,) frequencies and (segments, K, F) FFTs of the Hann-windowed, mean-removed, half-overlapping
    segments of (N, K) ``v`` (the segments of :func:`welch_spectra`, unscaled)."""
    from scipy.signal import get_window  # imported here: keeps the live nodes' start-up short

    step = nperseg - nperseg // 2
    win = get_window("hann", nperseg)
    seg = np.lib.stride_tricks.sliding_window_view(v, nperseg, axis=0)[::step]  # (segments, K, nperseg) view
    seg = seg - seg.mean(axis=-1, keepdims=True)
    seg *= win
    return np.asarray(np.fft.rfftfreq(nperseg, 1.0 / fs_hz), np.float64), np.fft.rfft(seg, axis=-1)


def _add_expected(
    out: list[Transmissibility],
    f: F64,
    wheel_spec: npt.NDArray[np.complex128],
    body: SprungBody,
    band_hz: tuple[float, float],
    coherence_min: float,
) -> None:
    """Fill each corner's expected curve and fit from the (segments, 4, F) wheel-motion segment FFTs: the
    cross-spectral matrix ``S_ww[f, i, j] = mean conj(W_i) W_j``, then ``H1_i = sum_j H_ij S_ij / S_ii``
    (``c_i = sum_j H_ij w_j``), fitted over the measured coherence as the measured curve is."""
    s_ww = np.einsum("sif,sjf->fij", np.conj(wheel_spec), wheel_spec) / wheel_spec.shape[0]  # (F, 4, 4)
    h = body.response(f)  # (F, 4, 4)
    with np.errstate(invalid="ignore", divide="ignore"):
        expected = (np.abs(np.einsum("fij,fij->fi", h, s_ww)) / np.real(np.einsum("fii->fi", s_ww))).T
    for k, tr in enumerate(out):  # four corners
        fit = _fit(f, expected[k], tr.coherence, band_hz, coherence_min)
        tr.expected_magnitude = np.asarray(expected[k], np.float64)
        tr.expected_natural_frequency_hz = fit.natural_frequency_hz
        tr.expected_damping_ratio = fit.damping_ratio


def welch_spectra(x: F64, y: F64, fs_hz: float, nperseg: int) -> tuple[F64, F64, F64, npt.NDArray[np.complex128]]:
    """Welch auto and cross spectral densities of (M, N) ``x`` and ``y`` along the last axis.

    What :func:`scipy.signal.welch` / :func:`scipy.signal.csd` return with their defaults (periodic Hann
    window, half overlap, constant detrend of each segment, one-sided density, mean over segments;
    ``test_chassis_transmissibility`` checks it to 1e-12): frequencies (F,), ``S_xx`` and ``S_yy`` (M, F)
    real, ``S_xy`` = mean of ``conj(X) Y`` (M, F). Written here because scipy's ``csd`` (1.17, on
    ``ShortTimeFFT``) detrends each segment in a separate Python call and costs ~20x this on a session;
    the three spectra also share one windowing and one FFT of each signal.
    """
    step = nperseg - nperseg // 2
    from scipy.signal import get_window  # imported here: keeps the live nodes' start-up short
    win = get_window("hann", nperseg)
    scale = 1.0 / (fs_hz * float(np.sum(win * win)))

    def segments_fft(v: F64) -> npt.NDArray[np.complex128]:
        seg = np.lib.stride_tricks.sliding_window_view(v, nperseg)[::step]  # (segments, nperseg) view
        seg = seg - seg.mean(axis=-1, keepdims=True)
        seg *= win
        return np.fft.rfft(seg, axis=-1)

    nf = nperseg // 2 + 1
    sxx, syy, sxy = np.empty((x.shape[0], nf)), np.empty((x.shape[0], nf)), np.empty((x.shape[0], nf), complex)
    for m in range(x.shape[0]):  # one channel at a time: the segment arrays are 2x the signal each
        fx, fy = segments_fft(x[m]), segments_fft(y[m])
        sxy[m] = np.mean(np.conj(fx) * fy, axis=0) * scale
        sxx[m] = np.mean(fx.real * fx.real + fx.imag * fx.imag, axis=0) * scale
        syy[m] = np.mean(fy.real * fy.real + fy.imag * fy.imag, axis=0) * scale
    # one-sided: double every bin but DC and (even length) Nyquist
    last = None if nperseg % 2 else -1
    for a in (sxy, sxx, syy):
        a[..., 1:last] *= 2.0
    return np.asarray(np.fft.rfftfreq(nperseg, 1.0 / fs_hz), np.float64), sxx, syy, sxy


def _fit(f: F64, mag: F64, coh: F64, band_hz: tuple[float, float], coherence_min: float) -> Transmissibility:
    """The SDOF fit of :func:`transmissibility` on one channel's ``|H1|`` and coherence."""
    use = (f >= band_hz[0]) & (f <= band_hz[1]) & (coh >= coherence_min) & np.isfinite(mag)
    fn, zeta, f_top, peak = np.nan, np.nan, np.nan, np.nan
    if use.sum() >= 4:
        fu_all, mu_all = f[use], mag[use]
        top = int(np.argmax(mu_all))
        f_top, peak = float(fu_all[top]), float(mu_all[top])
        f0 = _first_resonance_hz(fu_all, mu_all)
        # A car's corner is not a single-degree-of-freedom system (heave, roll, pitch and the other
        # corners couple in): fit the first resonance only, over half to 1.6 times its frequency.
        near = use & (f >= 0.5 * f0) & (f <= 1.6 * f0)
        if near.sum() < 4:
            near = use
        fu, mu, wu = f[near], mag[near], coh[near]
        local = float(np.interp(f0, fu_all, mu_all))
        z0 = 0.5 / np.sqrt(max(local * local - 1.0, 1e-3))  # from |T|max^2 = (1 + 4 z^2) / (4 z^2)

        def resid(p: F64) -> F64:
            return np.asarray(wu * (base_excitation_magnitude(fu, p[0], p[1]) - mu))

        from scipy.optimize import least_squares  # imported here: keeps the live nodes' start-up short
        sol = least_squares(
            resid, [f0, min(max(z0, 0.02), 1.5)], bounds=([band_hz[0], 0.005], [band_hz[1], 3.0])
        )
        fn, zeta = float(sol.x[0]), float(sol.x[1])
    return Transmissibility(np.asarray(f), np.asarray(mag), np.asarray(coh), fn, zeta, f_top, peak)


FIRST_PEAK_SHARE = 0.9
"""A local maximum of ``|H1|`` at least this share of the highest is a resonance (:func:`_first_resonance_hz`)."""


def _first_resonance_hz(f: F64, mag: F64) -> float:
    """The lowest frequency of (F,) increasing ``f`` where ``mag`` has a local maximum at least
    :data:`FIRST_PEAK_SHARE` of its highest: the body's first resonance. A corner's curve holds the body's
    heave, pitch and roll modes on the wheels, often as a plateau of peaks of nearly equal height; the
    highest of them jumps between modes with the noise (and between the measured and the expected curve),
    the first one does not."""
    if mag.size < 3:
        return float(f[int(np.argmax(mag))])
    inner = (mag[1:-1] >= mag[:-2]) & (mag[1:-1] >= mag[2:])
    local = np.concatenate([[mag[0] > mag[1]], inner, [mag[-1] > mag[-2]]])
    big = np.flatnonzero(local & (mag >= FIRST_PEAK_SHARE * float(np.max(mag))))
    return float(f[big[0]]) if big.size else float(f[int(np.argmax(mag))])


@dataclass
class DamperHistogram:
    """Damper velocity histogram of one corner.

    Attributes:
        bin_edges_mps: (B+1,) bin edges, m/s (bump positive).
        percent: (B,) share of time in each bin, %.
        bump_low, bump_high, rebound_low, rebound_high: share of time, %, in each quadrant (low/high
            speed split at the knees); the four sum to 100 less the share at exactly zero.
        knee_bump_mps, knee_rebound_mps: the knees the quadrants were split at, m/s (both positive).
    """

    bin_edges_mps: F64
    percent: F64
    bump_low: float
    bump_high: float
    rebound_low: float
    rebound_high: float
    knee_bump_mps: float = 0.025
    knee_rebound_mps: float = 0.025


def damper_histograms(
    damper_velocity_mps: npt.ArrayLike,
    knee_bump_mps: npt.ArrayLike = 0.025,
    knee_rebound_mps: npt.ArrayLike | None = None,
    limit_mps: float = 0.3,
    bins: int = 60,
) -> list[DamperHistogram]:
    """One :class:`DamperHistogram` per corner from (N, 4) damper velocities (bump positive), NaN ignored.

    The low/high-speed knee (the vehicle file's ``dampers`` section, default 25 mm/s) is where race
    dampers change from their bleed to their shim-stack regime: low speed is body motion (roll, pitch,
    heave), high speed is the road (kerbs, bumps). ``knee_bump_mps`` and ``knee_rebound_mps`` are one
    speed or (4,) per corner, m/s, positive; the rebound knee defaults to the bump knee. Values beyond
    ``limit_mps`` are counted in the outer bins.
    """
    v = as_array("damper_velocity_mps", damper_velocity_mps, (None, 4))
    kb = np.broadcast_to(np.asarray(knee_bump_mps, np.float64), (4,))
    kr = kb if knee_rebound_mps is None else np.broadcast_to(np.asarray(knee_rebound_mps, np.float64), (4,))
    if not (np.all(kb > 0) and np.all(kr > 0)):
        raise ChassisModelError(f"damper knees must be positive speeds, got bump {kb}, rebound {kr}")
    edges = np.linspace(-limit_mps, limit_mps, bins + 1)  # what np.histogram uses for bins=, range=
    out: list[DamperHistogram] = []
    for c in range(4):  # four corners
        vc = v[:, c][np.isfinite(v[:, c])]
        n = max(vc.size, 1)
        # bins + range (not the edges) takes numpy's uniform-bin path: same counts, no sort
        counts, _ = np.histogram(np.clip(vc, -limit_mps, limit_mps), bins=bins, range=(-limit_mps, limit_mps))
        out.append(
            DamperHistogram(
                edges,
                100.0 * counts / n,
                100.0 * float(np.sum((vc > 0) & (vc <= kb[c]))) / n,
                100.0 * float(np.sum(vc > kb[c])) / n,
                100.0 * float(np.sum((vc < 0) & (vc >= -kr[c]))) / n,
                100.0 * float(np.sum(vc < -kr[c])) / n,
                float(kb[c]),
                float(kr[c]),
            )
        )
    return out
