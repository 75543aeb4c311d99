"""Circuit, elevation and racing line.

The circuit is the project's own design (no real track data): a closed loop of about 5 km through
hand-placed control points joined by a periodic cubic spline, with a long start/finish straight,
two hairpins, a fast esses section, medium corners and a few metres of elevation change. The racing
line is the minimum-curvature line inside the track limits, found as a bounded linear least-squares
problem (``scipy.optimize.lsq_linear``), the usual first approximation of a racing line.

Frames: world ENU (x east, y north, z up), metres, origin at the start/finish line on the centreline.
The circuit runs counter-clockwise. Distances ``s`` are horizontal arc lengths along a path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import lsq_linear

from suspension_analysis.sim.errors import SimError

F64 = npt.NDArray[np.float64]

# Corners of the centreline as circles (centre x, centre y in m ENU, radius m, +1 left / -1 right
# turn), in driving order, counter-clockwise overall. Straights are the tangent lines between
# consecutive circles; the start/finish straight runs east along y = 0 from the last circle to the
# first. Radii: 25 m and 40 m hairpins, 60-110 m medium corners, 150-190 m fast sweepers.
_CORNERS = np.array([
    [1250.0, 25.0, 25.0, 1.0],      # T1 hairpin at the end of the main straight
    [1020.0, 165.0, 115.0, -1.0],   # T2 fast right
    [780.0, 300.0, 90.0, 1.0],      # T3 left
    [600.0, 560.0, 190.0, -1.0],    # T4 long right sweeper onto the back straight
    [-520.0, 640.0, 100.0, 1.0],    # T5 left at the west end
    [-400.0, 390.0, 60.0, -1.0],    # T6 right
    [-560.0, 220.0, 70.0, 1.0],     # T7 left
    [-760.0, 40.0, 40.0, 1.0],      # T8 hairpin onto the main straight
])


def _tangent(c1: F64, r1: float, d1: float, c2: F64, r2: float, d2: float) -> tuple[F64, F64]:
    """Departure point on circle 1 and arrival point on circle 2 of the connecting straight.

    A turn of direction d (+1 left) has its centre at p + d r n, n the left normal of travel, so
    the straight leaves at p1 = c1 - d1 r1 n and arrives at p2 = c2 - d2 r2 n. p2 - p1 must be
    along the direction u = (n_y, -n_x): n . (c2 - c1) = d2 r2 - d1 r1 =: delta, solved for the
    angle of n; u . (c2 - c1) > 0 picks the root.
    """
    dv = c2 - c1
    dist = float(np.hypot(*dv))
    delta = d2 * r2 - d1 * r1
    if abs(delta) >= dist:
        raise SimError("track: two corner circles overlap, no straight joins them")
    ang = np.arctan2(dv[1], dv[0]) + np.arccos(delta / dist)
    n = np.array([np.cos(ang), np.sin(ang)])
    return c1 - d1 * r1 * n, c2 - d2 * r2 * n


def _corner_polyline(corners: F64, step: float) -> F64:
    """Closed polyline (N, 2) of straights and arcs through the corner circles, ~``step`` m apart."""
    k = len(corners)
    legs = [_tangent(corners[i, :2], corners[i, 2], corners[i, 3],
                     corners[(i + 1) % k, :2], corners[(i + 1) % k, 2], corners[(i + 1) % k, 3])
            for i in range(k)]
    pts: list[F64] = []
    for i in range(k):
        c, r, d = corners[i, :2], corners[i, 2], corners[i, 3]
        arrive, leave = legs[i - 1][1], legs[i][0]
        a0 = np.arctan2(*(arrive - c)[::-1])
        a1 = np.arctan2(*(leave - c)[::-1])
        sweep = np.mod(d * (a1 - a0), 2 * np.pi)  # angle turned, always in the turn's direction
        m = max(int(np.ceil(r * sweep / step)), 1)
        ang = a0 + d * sweep * np.arange(m) / m
        pts.append(c + r * np.column_stack([np.cos(ang), np.sin(ang)]))
        p1, p2 = legs[i]
        m = max(int(np.ceil(np.hypot(*(p2 - p1)) / step)), 1)
        pts.append(p1 + (p2 - p1) * (np.arange(m) / m)[:, None])
    return np.vstack(pts)


@dataclass(frozen=True)
class Path3D:
    """A closed path sampled uniformly in horizontal arc length.

    Attributes:
        s_m: (N,) horizontal arc length from the start line, 0 <= s < length_m, m.
        xyz_m: (N, 3) ENU position, m.
        length_m: lap length (horizontal), m.
        x, y, z: periodic cubic splines of position over s (period length_m); derivatives with
            respect to s are exact derivatives of the same curve.
    """

    s_m: F64
    xyz_m: F64
    length_m: float
    x: CubicSpline
    y: CubicSpline
    z: CubicSpline

    def position(self, s: npt.ArrayLike, nu: int = 0) -> F64:
        """(N, 3) ``nu``-th derivative of position with respect to s at distances s (any real; wraps)."""
        q = np.mod(np.asarray(s, float), self.length_m)
        return np.column_stack([self.x(q, nu), self.y(q, nu), self.z(q, nu)])

    def heading(self, s: npt.ArrayLike) -> F64:
        """(N,) ENU heading of the horizontal tangent, rad (0 = east, CCW positive)."""
        d = self.position(s, 1)
        return np.arctan2(d[:, 1], d[:, 0])

    def curvature(self, s: npt.ArrayLike) -> F64:
        """(N,) signed horizontal curvature, 1/m (positive = turning left)."""
        d1, d2 = self.position(s, 1), self.position(s, 2)
        num = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        return num / np.hypot(d1[:, 0], d1[:, 1]) ** 3

    def grade(self, s: npt.ArrayLike) -> F64:
        """(N,) dz/ds (rise per horizontal metre)."""
        return self.position(s, 1)[:, 2]

    def vertical_curvature(self, s: npt.ArrayLike) -> F64:
        """(N,) d2z/ds2, 1/m (positive in a dip / compression, negative over a crest)."""
        return self.position(s, 2)[:, 2]


def _periodic_path(xy: F64, z: F64, ds: float) -> Path3D:
    """Resample a closed polyline (N, 2) with heights (N,) uniformly by horizontal arc length."""
    closed = np.vstack([xy, xy[:1]])
    zc = np.append(z, z[0])
    # chord-length parametrisation first, then re-parametrise by the true arc length
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    sx, sy, sz = (CubicSpline(u, c, bc_type="periodic") for c in (closed[:, 0], closed[:, 1], zc))
    fine = np.linspace(0.0, u[-1], 20 * len(u) + 1)
    seg = np.hypot(np.diff(sx(fine)), np.diff(sy(fine)))
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(arc[-1])
    n = max(int(round(length / ds)), 16)
    s = np.linspace(0.0, length, n + 1)
    uu = np.interp(s, arc, fine)
    pts = np.column_stack([sx(uu), sy(uu), sz(uu)])
    pts[-1] = pts[0]
    x, y, zz = (CubicSpline(s, pts[:, i], bc_type="periodic") for i in range(3))
    return Path3D(s[:-1], pts[:-1], length, x, y, zz)


@dataclass(frozen=True)
class Track:
    """The circuit: centreline, width and elevation.

    Attributes:
        centreline: :class:`Path3D` of the track centre (road surface height).
        width_m: track width, m (constant).
    """

    centreline: Path3D
    width_m: float


def elevation_m(s: F64, length_m: float, amplitude_m: float) -> F64:
    """Road height along the lap, m: a smooth periodic profile (a long hill and two shorter ones).

    z(s) = A (0.7 sin(2 pi s / L) + 0.25 sin(6 pi s / L + 1) + 0.05 sin(10 pi s / L + 2)) with
    A = ``amplitude_m``: the back straight climbs, the esses crest, the final sweeper dips.
    """
    w = 2.0 * np.pi * s / length_m
    return amplitude_m * (0.7 * np.sin(w) + 0.25 * np.sin(3.0 * w + 1.0) + 0.05 * np.sin(5.0 * w + 2.0))


def default_track(ds_m: float = 2.0, width_m: float = 13.0, elevation_amplitude_m: float = 10.0,
                  transition_m: float = 12.0) -> Track:
    """The project's circuit (about 5.2 km).

    Straights and arcs (:data:`_CORNERS`) are joined, then the polyline is smoothed with a
    periodic Gaussian filter of ``transition_m`` standard deviation, which turns the curvature
    steps at the tangent points into gradual (clothoid-like) transitions, as on a real road.

    Args:
        ds_m: sampling step along the centreline, m.
        width_m: track width, m.
        elevation_amplitude_m: height scale of :func:`elevation_m`, m.
        transition_m: smoothing length of the curvature transitions, m.
    """
    if ds_m <= 0 or width_m <= 0 or elevation_amplitude_m < 0 or transition_m < 0:
        raise SimError("track: ds_m and width_m must be > 0, the others >= 0")
    step = 1.0
    poly = _corner_polyline(_CORNERS, step)
    if transition_m > 0:
        poly = gaussian_filter1d(poly, transition_m / step, axis=0, mode="wrap")
    # start/finish line: the point of the main straight closest to the origin
    i0 = int(np.argmin(np.hypot(poly[:, 0], poly[:, 1]) + 1e6 * (np.abs(poly[:, 1]) > 1.0)))
    poly = np.roll(poly, -i0, axis=0)
    flat = _periodic_path(poly, np.zeros(len(poly)), ds_m)
    z = elevation_m(flat.s_m, flat.length_m, elevation_amplitude_m)
    return Track(_periodic_path(flat.xyz_m[:, :2], z, ds_m), width_m)


def circle_track(radius_m: float, ds_m: float = 1.0, width_m: float = 0.0) -> Track:
    """A flat circle of ``radius_m`` (counter-clockwise), for constant-radius tests."""
    if radius_m <= 0:
        raise SimError(f"circle_track: radius_m must be > 0, got {radius_m}")
    n = max(int(round(2 * np.pi * radius_m / ds_m)), 64)
    th = np.linspace(0.0, 2 * np.pi, n, endpoint=False) - np.pi / 2
    xy = radius_m * np.column_stack([np.cos(th), np.sin(th) + 1.0])
    return Track(_periodic_path(xy, np.zeros(n), ds_m), width_m)


def racing_line(track: Track, margin_m: float = 1.2, ds_m: float = 2.0, opt_step_m: float = 10.0) -> Path3D:
    """Minimum-curvature line within the track limits.

    Lateral offset n_i (m, positive to the left of the centreline) at each centreline point
    minimises sum(kappa_i^2) subject to |n_i| <= width/2 - margin. With p_i = c_i + n_i N_i and the
    curvature of an arc-length-parametrised curve kappa = x' y'' - y' x'', using the centreline's
    tangent T for the first derivatives makes kappa linear in n:
    kappa = T_x D2(c_y + N_y n) - T_y D2(c_x + N_x n), D2 the periodic second-difference operator.
    This is the standard linearised minimum-curvature problem; it is solved with bounded linear
    least squares (a library solver, not hand-written). The elevation is carried over from the
    centreline point each line point belongs to.

    Args:
        track: the circuit.
        margin_m: distance kept from each track edge, m (half a car width plus a little).
        ds_m: sampling step of the returned line, m.
        opt_step_m: spacing of the optimisation grid, m (the offsets are splined in between).
    """
    c = _periodic_path(track.centreline.xyz_m[:, :2], track.centreline.xyz_m[:, 2], opt_step_m)
    half = track.width_m / 2.0 - margin_m
    if half <= 0:
        return _periodic_path(track.centreline.xyz_m[:, :2], track.centreline.xyz_m[:, 2], ds_m)
    n = len(c.s_m)
    h = c.length_m / n
    t = c.position(c.s_m, 1)[:, :2]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    nrm = np.column_stack([-t[:, 1], t[:, 0]])
    i = np.arange(n)
    d2 = sp.csr_matrix((np.tile([1.0, -2.0, 1.0], n),
                        (np.repeat(i, 3), np.column_stack([i - 1, i, (i + 1) % n]).ravel() % n)),
                       shape=(n, n)) / h**2
    a = sp.diags(t[:, 0]) @ d2 @ sp.diags(nrm[:, 1]) - sp.diags(t[:, 1]) @ d2 @ sp.diags(nrm[:, 0])
    b = t[:, 0] * (d2 @ c.xyz_m[:, 1]) - t[:, 1] * (d2 @ c.xyz_m[:, 0])
    # dense trust-region reflective bounded least squares: a few seconds at this size (~530 unknowns)
    res = lsq_linear(a.toarray(), -b, bounds=(-half, half), method="trf", lsq_solver="exact", tol=1e-8)
    off = res.x
    xy = c.xyz_m[:, :2] + off[:, None] * nrm
    return _periodic_path(xy, c.xyz_m[:, 2], ds_m)
