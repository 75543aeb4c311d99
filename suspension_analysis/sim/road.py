"""Road roughness: ISO 8608 displacement spectra, periodic over the lap (every lap meets the same bumps)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.ndimage import uniform_filter1d

from suspension_analysis.sim.errors import SimError

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RoadParams:
    """Roughness of the circuit's surface.

    Attributes:
        gd_n0_m3: ISO 8608 displacement PSD G_d(n0) at n0 = 0.1 cycle/m, m^3. Class A roads are
            below 32e-6 (geometric mean 16e-6); a race track is much smoother: 1e-6 by default.
        waviness: exponent w of G_d(n) = G_d(n0) (n / n0)^-w (ISO 8608: 2).
        n_min, n_max: spatial frequency band generated, cycle/m (wavelengths 100 m to 0.2 m).
        left_right_correlation: correlation of the left and right wheel tracks (0..1).
        contact_length_m: tyre contact-patch length; the profile is averaged over it (the tyre
            envelops short bumps).
        ds_m: sampling step of the profile, m.
    """

    gd_n0_m3: float = 1e-6
    waviness: float = 2.0
    n_min: float = 0.01
    n_max: float = 5.0
    left_right_correlation: float = 0.5
    contact_length_m: float = 0.15
    ds_m: float = 0.05

    def __post_init__(self) -> None:
        if self.gd_n0_m3 < 0 or not 0 < self.n_min < self.n_max or self.ds_m <= 0:
            raise SimError("RoadParams: need gd_n0_m3 >= 0, 0 < n_min < n_max, ds_m > 0")
        if not 0 <= self.left_right_correlation <= 1:
            raise SimError("RoadParams.left_right_correlation must be in [0, 1]")


@dataclass(frozen=True)
class RoadProfile:
    """Left and right wheel-track heights over one lap (periodic).

    Attributes:
        ds_m: sampling step, m. length_m: lap length, m.
        z_m: (N, 2) height of the left and right tracks, m, N = length / ds.
    """

    ds_m: float
    length_m: float
    z_m: F64

    def height(self, s_m: npt.ArrayLike, side: int) -> F64:
        """Height (m) of track ``side`` (0 left, 1 right) at distances s (wraps every lap), linear."""
        n = self.z_m.shape[0]
        q = np.mod(np.asarray(s_m, float), self.length_m) / self.ds_m
        i = np.floor(q).astype(np.int64)
        f = q - i
        z = self.z_m[:, side]
        return np.asarray(z[i % n] * (1.0 - f) + z[(i + 1) % n] * f, float)


def iso8608_profile(length_m: float, params: RoadParams, rng: np.random.Generator) -> RoadProfile:
    """Random road of the given spectrum, periodic over ``length_m``.

    Harmonic synthesis: x(s) = sum_k A_k cos(2 pi n_k s + phi_k) with n_k = k / L,
    A_k = sqrt(2 G_d(n_k) dn) and uniform random phases, done with one inverse real FFT per track
    (rfft coefficient (N/2) A_k e^{i phi_k}). The right track mixes the left one's phases with its
    own: right = rho left + sqrt(1 - rho^2) independent.
    """
    n = int(round(length_m / params.ds_m))
    ds = length_m / n
    k = np.arange(n // 2 + 1)
    nk = k / length_m
    band = (nk >= params.n_min) & (nk <= params.n_max)
    gd = np.zeros_like(nk)
    gd[band] = params.gd_n0_m3 * (nk[band] / 0.1) ** (-params.waviness)
    amp = np.sqrt(2.0 * gd / length_m)

    def one() -> F64:
        phase = rng.uniform(0.0, 2.0 * np.pi, nk.size)
        return np.fft.irfft(0.5 * n * amp * np.exp(1j * phase), n=n)

    left = one()
    rho = params.left_right_correlation
    right = rho * left + np.sqrt(1.0 - rho * rho) * one()
    z = np.column_stack([left, right])
    win = max(int(round(params.contact_length_m / ds)), 1)
    if win > 1:
        z = uniform_filter1d(z, win, axis=0, mode="wrap")
    return RoadProfile(ds, length_m, z)
