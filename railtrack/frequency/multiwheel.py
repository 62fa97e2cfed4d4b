"""Several wheels on one rail: static equilibrium and the receptance matrix (docs/model.md section 9).

Static: ``EI w'''' + q(w) = Σ_j Q_j δ(x - x_j)`` on the trilinear law. The zone of each
support follows from the local deflection, so the zones are segments along the rail,
merged where the wheels' zones overlap. Given the segment boundaries the problem is
linear (:func:`railtrack.track.linebeam.solve_line`); the boundaries follow from
``w(b_i) = w23`` (inner/middle) or ``w12`` (middle/outer). The layout is found by
active-set iteration from the linear foundation (solve on the current layout, re-read the
zones from the deflection on a 5 mm grid, locate each crossing exactly), then refined by
Newton–Raphson on the boundary positions; finally the zone of every point on a 1 mm grid
is checked against its segment.

Dynamic: on each segment the tangent layer stiffnesses of its zone (as in
:mod:`railtrack.frequency.receptance`); ``α_jk(ω)`` is the rail displacement at ``x_j`` per unit
force at ``x_k``: one batched solve per frequency with the N unit loads as load cases.
"""
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..track.equilibrium import equilibrium_of, newton_fd
from ..errors import ConvergenceError, ParameterError, number, positive, require
from ..track.linebeam import solve_line
from .receptance import CHUNK, check_frequencies, rail_receptance, wave_parameter

__all__ = ["ZONE_NAMES", "wheel_positions", "BogieEquilibrium", "solve_bogie_equilibrium",
           "bogie_equilibrium_of", "ReceptanceMatrix", "receptance_matrix", "bogie_receptance"]

ZONE_NAMES = ("inner", "middle", "outer")
GRID = 5e-3   # m, grid on which the zones are read off the deflection
CHECK = 1e-3  # m, grid of the final zone check


MAX_WHEELS = 16
"""Most wheels on one rail: four 4-axle vehicles' worth of one side."""
MAX_SPREAD = 60.0
"""Largest distance between the first and the last wheel, m (about two coaches; the
equilibrium's grid and the receptance system grow with it)."""


def wheel_positions(n_wheels=None, spacing=None, positions=None):
    """Wheel positions (m): ``x_j = -(j - 1) S`` for N wheels, or the given list.

    Wheel 1 leads (the train runs towards +x). Raises :class:`ParameterError` for a
    count < 1 or > :data:`MAX_WHEELS`, a spacing <= 0, positions that are not finite and
    distinct, or a span over :data:`MAX_SPREAD`.
    """
    if positions is not None:
        require(n_wheels is None and spacing is None,
                "give either --positions or --wheels/--spacing, not both")
        x = np.array([number("wheel position", v, "m") for v in positions], dtype=float)
        require(x.size >= 1, "--positions: need at least one wheel position (m)")
    else:
        require(n_wheels is not None, "--spacing needs --wheels N")
        require(float(n_wheels).is_integer() and n_wheels >= 1,
                f"--wheels must be an integer >= 1, got {n_wheels!r}")
        n = int(n_wheels)
        if n == 1 and spacing is None:
            spacing = 1.0
        require(spacing is not None, f"--wheels {n} needs --spacing S (m, > 0)")
        x = -np.arange(n) * positive("--spacing", spacing, "m")
    require(x.size <= MAX_WHEELS, f"at most {MAX_WHEELS} wheels on one rail, got {x.size}")
    require(np.ptp(x) <= MAX_SPREAD, f"the wheels span {np.ptp(x):g} m; at most {MAX_SPREAD:g} m "
            "(the static and dynamic solutions grow with the span; wheels farther apart are "
            "computed one at a time)")
    gaps = np.diff(np.sort(x))
    require(np.all(gaps > 1e-6), "wheel positions must be distinct (at least 1 µm apart), "
            f"got {x.tolist()}")
    return x


@dataclass(frozen=True)
class BogieEquilibrium:
    """Static state of the rail under several wheel loads."""

    positions: np.ndarray
    """Wheel positions x_j, m, shape (N,), in wheel order."""
    loads: np.ndarray
    """Wheel loads Q_j, N, shape (N,)."""
    w0: np.ndarray
    """Rail displacement under each wheel, m, shape (N,)."""
    boundaries: np.ndarray
    """Zone boundaries along the rail, m, increasing, shape (B,)."""
    zone_ids: tuple
    """Zone of each of the B + 1 segments (0 inner, 1 middle, 2 outer), left to right."""
    law: object
    """The :class:`~railtrack.track.equivalent.TrilinearLaw` used."""
    EI: float
    """Rail bending stiffness, N m²."""
    iterations: int
    """Layout updates plus Newton iterations taken."""

    def layers(self):
        """Tangent ``(k_pad, k_ballast)`` (N/m²) of each segment, left to right."""
        z = self.law.zone_layers()
        return [z[i] for i in self.zone_ids]

    def segments(self):
        """List of ``{start, end, zone, k_pad, k_ballast}`` along x (``None``: infinite)."""
        edges = [None] + [float(b) for b in self.boundaries] + [None]
        return [{"start": edges[i], "end": edges[i + 1], "zone": ZONE_NAMES[z],
                 "k_pad": kp, "k_ballast": kb}
                for i, (z, (kp, kb)) in enumerate(zip(self.zone_ids, self.layers()))]

    def displacement(self, x):
        """Static rail displacement ``w(x)`` (m) at positions ``x`` (m, 1-D)."""
        return _solve(self.law, self.EI, self.positions, self.loads, self.boundaries,
                      self.zone_ids).displacement(x)[..., 0].real


def _nodes(positions, boundaries):
    """Nodes (boundaries and wheels) in increasing order, per node the wheel index or -1,
    and the permutation of ``concatenate([boundaries, positions])`` that sorts them."""
    nodes = np.concatenate([boundaries, positions])
    tag = np.concatenate([np.full(boundaries.size, -1), np.arange(positions.size)])
    order = np.argsort(nodes, kind="stable")
    return nodes[order], tag[order], order


def _interval_zones(tag, zone_ids):
    """Zone of each of the ``len(tag) + 1`` intervals between nodes (zones change at
    boundaries only)."""
    return [zone_ids[0]] + [zone_ids[k] for k in np.cumsum(tag < 0)]


def _solve(law, EI, positions, loads, boundaries, zone_ids):
    """Linear solve on a layout; ``boundaries`` may carry a batch, ``batch + (B,)``, in
    which every member keeps the node order of the first (Newton probes)."""
    boundaries = np.asarray(boundaries, dtype=float)
    batch = boundaries.shape[:-1]
    _, tag, order = _nodes(positions, boundaries.reshape(-1, boundaries.shape[-1])[0]
                           if batch else boundaries)
    every = np.concatenate([boundaries, np.broadcast_to(positions, batch + positions.shape)],
                           axis=-1)
    zones = _interval_zones(tag, zone_ids)
    affine = law.zone_affine()
    k = np.array([affine[z][0] for z in zones])
    c = np.array([affine[z][1] for z in zones])
    forces = np.where(tag >= 0, loads[np.maximum(tag, 0)], 0.0)[:, None]
    return solve_line(np.broadcast_to(-k / EI + 0j, batch + k.shape), every[..., order], EI,
                      forces, offsets=np.broadcast_to(-c / k, batch + k.shape))


def _zone_of(law, w):
    return np.where(w >= law.w23, 0, np.where(w >= law.w12, 1, 2))


def _targets(law, zone_ids):
    """Transition displacement at each boundary between consecutive segments."""
    return np.array([law.w23 if min(a, b) == 0 else law.w12
                     for a, b in zip(zone_ids[:-1], zone_ids[1:])])


def _read_layout(law, sol, grid):
    """Zones and exact crossing positions read off a solution's deflection on ``grid``."""
    w = sol.displacement(grid)[..., 0].real
    z = _zone_of(law, w)
    ids, bounds = [int(z[0])], []
    for i in np.nonzero(np.diff(z))[0]:
        a, b = int(z[i]), int(z[i + 1])
        step = 1 if b > a else -1
        for zz in range(a + step, b + step, step):  # a skipped middle zone is inserted
            target = law.w23 if min(ids[-1], zz) == 0 else law.w12

            def g(x):
                return sol.displacement([x])[0, 0].real - target

            bounds.append(brentq(g, grid[i], grid[i + 1], xtol=1e-13, rtol=1e-15))
            ids.append(zz)
    return tuple(ids), np.array(bounds)


def _newton(law, EI, positions, loads, zone_ids, b, tol, max_iter):
    targets = _targets(law, zone_ids)
    _, tag, order = _nodes(positions, b)
    scale = law.w23

    def residual(bb):
        sol = _solve(law, EI, positions, loads, bb, zone_ids)
        vals = sol.node_values()[..., 0].real  # batch + (nodes,)
        return vals[..., tag < 0] - targets

    def ordered(bb):  # the boundaries keep their places among the wheels
        return bool(np.all(np.diff(np.concatenate([bb, positions])[order]) > 0))

    found = newton_fd(residual, b, 1e-7, tol * scale, max_iter, admissible=ordered)
    if found is not None:
        return found
    raise ConvergenceError(
        f"static equilibrium under {positions.size} wheels: Newton–Raphson for the zone "
        f"boundaries did not converge in {max_iter} iterations")


def solve_bogie_equilibrium(law, EI, positions, loads, w_limit=np.inf, tol=1e-10,
                            max_iter=60, max_layouts=40):
    """Static equilibrium of the infinite rail under point loads.

    Parameters
    ----------
    law : TrilinearLaw
        Equivalent track characteristic.
    EI : float
        Rail bending stiffness, N m².
    positions : array_like, shape (N,)
        Wheel positions, m (distinct).
    loads : float or array_like, shape (N,)
        Wheel loads, N (> 0).
    w_limit : float
        Applicability limit, m: a rail displacement beyond it raises :class:`ParameterError`.
    tol : float
        Newton tolerance on the transition displacements, relative to ``w23``.

    Returns
    -------
    BogieEquilibrium
    """
    positions = np.asarray(positions, dtype=float).reshape(-1)
    loads = np.broadcast_to(np.asarray(loads, dtype=float), positions.shape).copy()
    for Q in loads:
        positive("load", Q, "N")
    EI = positive("EI", EI, "N m^2")
    beta = (law.slopes[0] / (4 * EI)) ** 0.25
    reach = 6.0 / beta  # beyond it every wheel's deflection is far below w12
    lo, hi = positions.min() - reach, positions.max() + reach
    grid = np.linspace(lo, hi, int(np.ceil((hi - lo) / GRID)) + 1)
    zone_ids, b = (2,), np.zeros(0)
    iterations = 0
    for _ in range(max_layouts):
        sol = _solve(law, EI, positions, loads, b, zone_ids)
        new_ids, new_b = _read_layout(law, sol, grid)
        iterations += 1
        if new_ids == zone_ids:
            if b.size:
                b, it = _newton(law, EI, positions, loads, zone_ids, new_b, tol, max_iter)
                iterations += it
            sol = _solve(law, EI, positions, loads, b, zone_ids)
            if _read_layout(law, sol, grid)[0] == zone_ids:
                break
            new_ids, new_b = _read_layout(law, sol, grid)
        zone_ids, b = new_ids, new_b
    else:
        raise ConvergenceError(
            f"static equilibrium under {positions.size} wheels: the zone layout did not "
            f"settle in {max_layouts} updates")
    eq = BogieEquilibrium(positions, loads, np.zeros(0), b, zone_ids, law, EI, iterations)
    _check_zones(eq, lo, hi)
    w0 = eq.displacement(positions)
    if w0.max() > w_limit:
        raise ParameterError(
            f"wheel loads {loads.max():.6g} N give a rail displacement of "
            f"{w0.max() * 1e3:.4g} mm, beyond the applicability limit of the bilinear "
            f"approximation ({w_limit * 1e3:.4g} mm); allowed: loads whose rail "
            "displacement stays below the limit")
    return BogieEquilibrium(positions, loads, w0, b, zone_ids, law, EI, iterations)


def _check_zones(eq, lo, hi):
    """Every point of a fine grid lies in a segment of its own zone (tiny zones missed?)."""
    x = np.linspace(lo, hi, int(np.ceil((hi - lo) / CHECK)) + 1)
    w = eq.displacement(x)
    seg = np.searchsorted(eq.boundaries, x, side="right")
    want = np.array(eq.zone_ids)[seg]
    law, eps = eq.law, 1e-9 * eq.law.w23
    ok = np.where(want == 0, w >= law.w23 - eps,
                  np.where(want == 1, (w >= law.w12 - eps) & (w < law.w23 + eps),
                           w < law.w12 + eps))
    if not np.all(ok):
        raise ConvergenceError(
            "static equilibrium: the zone layout found does not match the deflection at "
            f"x = {x[~ok][0]:.4f} m (a zone shorter than {GRID * 1e3:g} mm?)")


def bogie_equilibrium_of(params, pad, positions, load=None):
    """Equilibrium of a parameter set's pad variant under wheels at ``positions`` (m).

    Every wheel carries ``load`` (default: the parameter set's). One wheel: today's
    single-wheel solution (:func:`railtrack.track.equilibrium.equilibrium_of`), its zones
    written as segments.
    """
    positions = np.asarray(positions, dtype=float).reshape(-1)
    variant = params.variant(pad)
    Q = params.load if load is None else load
    if positions.size == 1:
        eq = equilibrium_of(params, pad, Q)
        zone_ids = tuple(range(3 - eq.n_active, 3))
        ends = np.cumsum(eq.active_zones()[1])
        x0 = positions[0]
        b = np.concatenate([x0 - ends[::-1], x0 + ends])
        ids = zone_ids[::-1] + zone_ids[1:]
        return BogieEquilibrium(positions, np.array([eq.load]), np.array([eq.w0]), b, ids,
                                eq.law, eq.EI, eq.iterations)
    return solve_bogie_equilibrium(variant.law, params.EI, positions, Q,
                                   w_limit=variant.w_limit)


@dataclass(frozen=True)
class ReceptanceMatrix:
    """Rail receptance matrix at the wheels."""

    f: np.ndarray
    """Frequencies, Hz, shape (n,)."""
    alpha: np.ndarray
    """``α_jk``: rail displacement at wheel j per unit force at wheel k, m/N, shape (n, N, N)."""
    positions: np.ndarray
    """Wheel positions, m, shape (N,)."""
    pad_factor: np.ndarray
    """Pad ``K*(ω)/K``, shape (n,)."""
    ballast_factor: np.ndarray
    """Ballast ``K*(ω)/K``, shape (n,)."""
    damping: str
    """Damping law used."""


def receptance_matrix(f, EI, m, ms, layers, boundaries, positions, pad_factor,
                      ballast_factor):
    """Receptance matrix ``α_jk(ω)`` of the piecewise-homogeneous track, m/N.

    Parameters
    ----------
    f : array_like, shape (n,)
        Frequencies, Hz (> 0).
    EI, m, ms : float
        Rail bending stiffness (N m²), rail and sleeper mass per length (kg/m).
    layers : sequence of (k_pad, k_ballast), length B + 1
        Tangent layer stiffnesses of each segment along x, N/m².
    boundaries : array_like, shape (B,)
        Segment boundaries, m, increasing.
    positions : array_like, shape (N,)
        Wheel positions, m (distinct, not on a boundary).
    pad_factor, ballast_factor : array_like, shape (n,)
        Layer stiffness factors ``K*/K``.

    Returns
    -------
    ndarray, shape (n, N, N), complex
    """
    f = check_frequencies(f)
    positions = np.asarray(positions, dtype=float).reshape(-1)
    boundaries = np.asarray(boundaries, dtype=float).reshape(-1)
    nodes, tag, _ = _nodes(positions, boundaries)
    k = np.asarray(layers, dtype=float)[_interval_zones(tag, list(range(len(layers))))]
    lam = wave_parameter(f, EI, m, ms, k, pad_factor, ballast_factor)
    N = positions.size
    forces = np.zeros((nodes.size, N))
    wheel_nodes = np.nonzero(tag >= 0)[0]
    forces[wheel_nodes, tag[wheel_nodes]] = 1.0
    order = np.argsort(tag[wheel_nodes])  # node rows of wheels 1..N in wheel order
    out = []
    for i in range(0, f.size, CHUNK):
        vals = solve_line(lam[i:i + CHUNK], nodes, EI, forces).node_values()
        out.append(vals[:, wheel_nodes[order], :])
    return np.concatenate(out)


def bogie_receptance(params, pad, f, positions, damping="hysteretic", homogeneous=False,
                     load=None, equilibrium=None):
    """Receptance matrix of a parameter set's pad variant under wheels at ``positions``.

    The foundation is linearised at the multi-wheel equilibrium (``equilibrium``, or
    solved here under ``load`` per wheel); ``homogeneous`` uses the inner zone's
    stiffnesses everywhere; ``damping`` as in :func:`railtrack.frequency.receptance.rail_receptance`.
    One wheel without ``equilibrium``: today's :func:`~railtrack.frequency.receptance.rail_receptance`.
    """
    f = check_frequencies(f)
    positions = np.asarray(positions, dtype=float).reshape(-1)
    if positions.size == 1 and equilibrium is None:  # today's single-wheel receptance
        r = rail_receptance(params, pad, f, damping, homogeneous, load)
        return ReceptanceMatrix(r.f, r.alpha[:, None, None], positions, r.pad_factor,
                                r.ballast_factor, damping)
    eq = equilibrium if equilibrium is not None else bogie_equilibrium_of(
        params, pad, positions, load)
    layers, boundaries = eq.layers(), eq.boundaries
    if homogeneous:
        layers, boundaries = [eq.law.zone_layers()[0]], np.zeros(0)
    pd, bd = params.layer_damping(pad)
    omega = 2 * np.pi * f
    pf, bf = pd.factor(damping, omega), bd.factor(damping, omega)
    alpha = receptance_matrix(f, params.EI, params.m, params.ms, layers, boundaries,
                              eq.positions, pf, bf)
    return ReceptanceMatrix(f, alpha, eq.positions, pf, bf, damping)
