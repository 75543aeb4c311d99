"""Suspension transmissibility per corner and damper velocity histograms.

Transmissibility is the ratio of chassis-corner motion to wheel (road) motion against frequency. The
wheel's vertical displacement is the chassis corner's plus the wheel travel (travel is bump positive:
the wheel moves up towards the chassis), ``z_w = z_c + x_w``. Displacement and acceleration give the
same ratio (both are the displacement spectra times ``-(2 pi f)^2``), so callers may pass accelerations
and avoid the drift of double integration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from suspension_analysis.chassis._checks import F64, as_array, same_length
from suspension_analysis.chassis.model_errors import ChassisModelError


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
    """

    frequency_hz: F64
    magnitude: F64
    coherence: F64
    natural_frequency_hz: float
    damping_ratio: float
    peak_frequency_hz: float = float("nan")
    peak_magnitude: float = float("nan")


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
    ``|H1|`` around its highest peak (0.5 to 1.6 times the peak frequency) where the coherence is at least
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
) -> list[Transmissibility]:
    """:func:`transmissibility` of K channels at once: (N, K) wheel and chassis motions, one result per
    column. The spectra of all channels come from one :func:`scipy.signal.csd` call (``S_xx``, ``S_yy``
    and ``S_xy`` stacked; ``welch`` and ``coherence`` are that same estimate, ``coherence`` =
    ``|S_xy|^2 / (S_xx S_yy)``), instead of five calls per channel.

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
    return out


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
    fn, zeta, f0, peak = np.nan, np.nan, np.nan, np.nan
    if use.sum() >= 4:
        f0 = float(f[use][np.argmax(mag[use])])
        # A car's corner is not a single-degree-of-freedom system (heave, roll, pitch and the other
        # corners couple in): fit the dominant resonance only, over half to 1.6 times its frequency.
        near = use & (f >= 0.5 * f0) & (f <= 1.6 * f0)
        if near.sum() < 4:
            near = use
        fu, mu, wu = f[near], mag[near], coh[near]
        peak = float(mu.max())
        z0 = 0.5 / np.sqrt(max(peak * peak - 1.0, 1e-3))  # from |T|max^2 = (1 + 4 z^2) / (4 z^2)

        def resid(p: F64) -> F64:
            return np.asarray(wu * (base_excitation_magnitude(fu, p[0], p[1]) - mu))

        from scipy.optimize import least_squares  # imported here: keeps the live nodes' start-up short
        sol = least_squares(
            resid, [f0, min(max(z0, 0.02), 1.5)], bounds=([band_hz[0], 0.005], [band_hz[1], 3.0])
        )
        fn, zeta = float(sol.x[0]), float(sol.x[1])
    return Transmissibility(np.asarray(f), np.asarray(mag), np.asarray(coh), fn, zeta, f0, peak)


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
