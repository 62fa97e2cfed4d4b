"""MIMO fits of a bogie's receptance matrix on a grid of static wheel loads (MODEL.md 8, 9).

The several-wheel companion of :mod:`railtrack.statespace.loadfits`: for wheels at fixed
``positions`` on one pad, every wheel carrying the same static load ``F``, the causal
receptance matrix is fitted (:func:`railtrack.statespace.mimo.fit_receptance_matrix`) at a
grid of loads, and the model at any ``F`` in between is the positive blend of its two
neighbours, ``(1 - λ) α_j + λ α_j+1`` (a parallel connection). Passive by the same two
lines as for one wheel, as a matrix: ``Y + Y^H`` of the blend is the positive combination
of two positive semidefinite matrices, and its poles are the parts'.

Transitions. Under several wheels the foundation's zones appear under each wheel, merge
between wheels and split again; every change of the equilibrium's zone layout
(``zone_ids``) is a load where the receptance has a square-root onset. They are found by
scanning the range and bisecting each change of the layout to :data:`TRANSITION_XTOL`;
``λ`` is linear in ``sqrt(F - o_j)`` with ``o_j`` the highest such load at or below the
interval (:func:`railtrack.statespace.loadfits.blend_weights`), and the grid is refined by
bisection until the blend is within :data:`BLEND_TOL` of the analytical matrix at
checkpoints inside every interval (error relative to the largest entry per frequency).

Static deflection per wheel ``p``: cubic Hermite through the equilibrium's ``w0_p`` with
the exact slopes ``dw0_p/dF = Σ_k α_pk(ω → 0)`` (all loads move together).

Document ``models/load_fits/bogie_<layout>.json``: the keys of a one-wheel load-fits
document (``grid`` entries with ``A`` (n, n), ``B`` (n, N), ``C`` (N, n), and per-wheel
``static_deflection``, ``static_compliance`` lists), plus ``positions``, ``n_wheels``.
"""
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import ConvergenceError, StaleFitError
from ..frequency.multiwheel import bogie_receptance, solve_bogie_equilibrium
from ..outputs import MARKER, write_json
from .fits import BOGIE_PAD, FIT_BAND, _read_fit, bogie_layout, load_bogie_fit
from .loadfits import (CHECK_F, FORMAT, LOAD_MIN, LoadFits, _hermite, _variant,
                       load_fits_dir, refine_load_grid, summarise_check)
from .mimo import MatrixStateSpace, fit_receptance_matrix, matrix_passivity

__all__ = ["BLEND_TOL", "TRANSITION_XTOL", "bogie_load_fits_path", "bogie_transitions",
           "bogie_load_limit", "make_bogie_load_fits", "BogieLoadFits", "bogie_dense_check",
           "write_bogie_load_fits", "read_bogie_load_fits", "matrix_rel_error"]

BLEND_TOL = 0.0045
"""Refinement target: max error of the blend over 6–700 Hz, relative to the largest entry."""
MIN_INTERVAL = 1.0
"""N: intervals this short are not split further. Just above the load where inner zones
appear under the bogie the receptance moves 1 % within 0.01 N and the fits under zones a
few mm long stay near 0.8 % (passivity enforcement): refining there cannot help; the
dense check records what is left."""
GRID_TARGET = 0.003
"""Fit target (6–700 Hz) of the grid fits, passive as fitted or after enforcement (under
the light bogie every fit of 10-17 pole pairs is non-passive above 5 kHz, and enforcement
keeps only the 10-pair fit near its 0.2 %)."""
TRANSITION_XTOL = 1e-3
"""N: a layout change is located to this, or as close as the equilibrium solver resolves
(it refuses zones shorter than 5 mm, which exist within a few N of a change)."""
_SCAN = 240  # loads of the scan for layout changes
_LOAD_STEP = 100.0


def bogie_load_fits_path(params, positions):
    return load_fits_dir(params) / f"bogie_{bogie_layout(positions)}.json"


def _eq(params, pad, positions, F, limit=True):
    v = _variant(params, pad)
    return solve_bogie_equilibrium(v.law, params.EI, positions, F,
                                   w_limit=v.w_limit if limit else np.inf)


def _matrix(params, pad, eq, f):
    return bogie_receptance(params, pad, f, eq.positions, "causal", equilibrium=eq).alpha


def matrix_rel_error(H, ref):
    """Max over frequency of ``max |H - ref| / max |ref|`` (entries per frequency);
    ``H``, ``ref`` shape (n, N, N)."""
    return float(np.max(np.abs(H - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2))))


def bogie_load_limit(params, positions, pad=BOGIE_PAD):
    """Largest common wheel load served, N: where the largest wheel's ``w0`` reaches the
    pad's applicability limit, floored to 100 N."""
    v = _variant(params, pad)

    def excess(F):
        return float(np.max(_eq(params, pad, positions, F, False).w0)) - v.w_limit

    hi = params.load
    while excess(hi) < 0:
        hi *= 1.25
    f = brentq(excess, LOAD_MIN, hi, xtol=1e-3)
    return float(np.floor(f / _LOAD_STEP) * _LOAD_STEP)


def bogie_transitions(params, positions, lo, hi, pad=BOGIE_PAD, brackets=False):
    """Loads (N) in ``(lo, hi)`` where the equilibrium's zone layout changes, increasing:
    the first load found with the new layout (``brackets``: pairs ``(a, b)``, ``a`` the
    last load found with the old one)."""
    def layout(F):
        return _eq(params, pad, positions, F).zone_ids

    F = np.linspace(lo, hi, _SCAN)
    ids = [layout(x) for x in F]
    out = []
    for a, b, ia, ib in zip(F, F[1:], ids, ids[1:]):
        if ia == ib:
            continue
        while b - a > TRANSITION_XTOL:  # bisect to the last load with the old layout
            m = 0.5 * (a + b)
            try:
                new = layout(m)
            except ConvergenceError:  # a zone a few mm long: the solver's resolution
                break
            if new == ia:
                a = m
            else:
                b = m
        if b - a > TRANSITION_XTOL:
            t = _refine_transition(params, pad, positions, a, b)
            a, b = min(a, t), t
        out.append((float(a), float(b)) if brackets else float(b))
    return out


def _threshold_gaps(eq):
    """Signed gaps ``w_ext − w_t`` (m) of every local extremum of the static deflection to
    the zone thresholds ``w12``, ``w23``: a zone appears, merges or splits where one of
    them passes 0. Array over (extremum, threshold), extrema sorted along the rail."""
    x = np.arange(eq.positions.min() - 8.0, eq.positions.max() + 8.0, 0.005)
    w = eq.displacement(x)
    i = np.nonzero((np.diff(np.sign(np.diff(w))) != 0))[0] + 1
    ext = []
    for k in i:  # parabola through the three samples about each extremum
        y0, y1, y2 = w[k - 1], w[k], w[k + 1]
        den = y0 - 2 * y1 + y2
        ext.append(y1 - (y2 - y0) ** 2 / (8 * den) if den != 0 else y1)
    thr = np.array([eq.law.w12, eq.law.w23])
    return np.subtract.outer(np.array(ext), thr)


def _refine_transition(params, pad, positions, a, b):
    """The load in ``[a, b]`` where the layout of ``a`` ends: the extremum gap closest to
    0 at ``a``, followed on the old layout (``a``, ``a − 1``, ``a − 2`` N) and extrapolated
    to 0 by a quadratic (the solver refuses zones under 5 mm, so the bracket from the
    bisection can stay N wide while the receptance moves by 7 % across it)."""
    try:
        eqs = [_eq(params, pad, positions, F) for F in (a - 2.0, a - 1.0, a)]
    except ConvergenceError:
        return b
    if len({e.zone_ids for e in eqs}) != 1:
        return b
    gaps = [_threshold_gaps(e) for e in eqs]
    if len({g.shape for g in gaps}) != 1 or gaps[-1].size == 0:
        return b
    k = np.unravel_index(np.argmin(np.abs(gaps[-1])), gaps[-1].shape)
    y = np.array([g[k] for g in gaps])
    coef = np.polyfit([-2.0, -1.0, 0.0], y, 2)
    roots = [r.real for r in np.roots(coef) if abs(r.imag) < 1e-12 and 0 <= r.real <= b - a]
    return float(a + min(roots)) if roots else b


def _origin(transitions, a):
    below = [t for t in transitions if t <= a * (1 + 1e-12)]
    return max(below) if below else 0.0


def _grid_point(params, pad, positions, F, base=None, fit_at=None):
    """Grid entry at the common load ``F``: at the parameter set's load the stored bogie fit
    ``base`` (so the FMU there is today's), elsewhere a new MIMO fit of the matrix at
    ``fit_at`` (default ``F``; at a layout change the last load of the old layout, where the
    new zones have length 0: the receptance is continuous there, and a fit under zones a
    few mm long cannot be made passive without losing 0.8 %)."""
    eq = _eq(params, pad, positions, F)
    eq_fit = eq if fit_at is None else _eq(params, pad, positions, fit_at)
    if F == params.load and base is not None:
        entry = MatrixStateSpace.from_dict(base).to_dict()
        rec = {k: base[k] for k in ("max_rel_error_6_700", "max_rel_error_band",
                                    "static_rel_error", "passive", "passivity_margin",
                                    "passivity_enforced")}
        w0 = [float(w) for w in base["static_deflection"]]
    else:
        fit = fit_receptance_matrix(lambda f: _matrix(params, pad, eq_fit, f), FIT_BAND,
                                    target_core=GRID_TARGET, passive_tries=2)
        entry = fit.model.to_dict()
        rec = {"max_rel_error_6_700": fit.max_rel_error_6_700,
               "max_rel_error_band": fit.max_rel_error_band,
               "static_rel_error": fit.static_rel_error, "passive": fit.passivity.passive,
               "passivity_margin": fit.passivity.margin, "passivity_enforced": fit.enforced}
        w0 = [float(w) for w in eq.w0]
    a0 = _matrix(params, pad, eq, np.array([1e-6]))[0].real
    entry.update(rec)
    if fit_at is not None:
        entry["fitted_at"] = float(fit_at)
    entry.update({"load": float(F), "order": len(entry["A"]), "static_deflection": w0,
                  "static_compliance": [float(c) for c in a0.sum(axis=1)],
                  "zones": [int(z) for z in eq.zone_ids]})
    return entry


def _blend_error(ea, eb, lam, alpha):
    resp = ((1 - lam) * MatrixStateSpace.from_dict(ea).freqresp(CHECK_F)
            + lam * MatrixStateSpace.from_dict(eb).freqresp(CHECK_F))
    return matrix_rel_error(resp, alpha)


def make_bogie_load_fits(params, positions, pad=BOGIE_PAD, tol=BLEND_TOL, progress=None,
                         max_points=200, check_loads=None):
    """Grid fits of the bogie at ``positions`` (m), refined until the blend meets ``tol``;
    returns the document (with its dense check)."""
    positions = [float(x) for x in positions]
    try:
        base = load_bogie_fit(params, positions)
    except StaleFitError:
        base = None
    if base is None and progress:
        progress(f"bogie {bogie_layout(positions)}: no current stored fit at "
                 f"{params.load:g} N; fitting it with the grid")
    lo, hi = LOAD_MIN, bogie_load_limit(params, positions, pad)
    brackets = bogie_transitions(params, positions, lo, hi, pad, brackets=True)
    trans = [b for _, b in brackets]
    below = {b: a for a, b in brackets}
    loads = sorted({lo, hi, float(params.load), *trans})
    pts = {F: _grid_point(params, pad, positions, F, base, below.get(F)) for F in loads}
    loads, pts, unrefined = refine_load_grid(
        loads, pts, trans,
        lambda F: _matrix(params, pad, _eq(params, pad, positions, F), CHECK_F),
        lambda F: _grid_point(params, pad, positions, F, base), _blend_error, tol,
        what="bogie load fits", max_points=max_points, skip_unresolved=True,
        min_interval=MIN_INTERVAL, midpoints=(0.5, 0.75, 0.9), progress=progress)
    if progress:
        progress(f"bogie {bogie_layout(positions)}: {len(loads)} grid loads "
                 f"{lo:.6g}-{hi:.6g} N")
    doc = {
        MARKER: "load fits", "format": FORMAT, "pad": pad, "load_min": lo, "load_max": hi,
        "static_load": params.load, "transition_loads": trans,
        "transition_brackets": [list(ab) for ab in brackets],
        "n_wheels": len(positions), "positions": positions,
        "origins": [_origin(trans, a) for a in loads[:-1]],
        "blend": "between grid loads F_j <= F <= F_j+1 (every wheel at F): (1 - lam) "
                 "model_j + lam model_j+1 (parallel connection), lam = (sqrt(F - o_j) - "
                 "sqrt(F_j - o_j)) / (sqrt(F_j+1 - o_j) - sqrt(F_j - o_j)), o_j = origins[j]",
        "static_curve": "w0_p(F) per wheel p: cubic Hermite in F through (load, "
                        "static_deflection[p]) with slopes static_compliance[p] "
                        "(dw0_p/dF, m/N, all wheels at F); linear outside the grid",
        "grid": [pts[F] for F in loads], "band": list(FIT_BAND), "blend_tolerance": tol,
        "unrefined_intervals": unrefined,
        "damping": "causal (generalised Maxwell, models/causal.json)",
        "parameter_digest": params.digest, "fit_digest": params.fit_digest,
        "parameter_set": params.name,
        "units": {"input": "N", "output": "m", "A": "1/s", "load": "N"},
    }
    doc["dense_check"] = bogie_dense_check(params, BogieLoadFits.from_document(doc),
                                           check_loads)
    return doc


@dataclass(frozen=True)
class BogieLoadFits(LoadFits):
    """The load-grid MIMO fits of one bogie layout, ready to evaluate at any common load
    (``models``: :class:`MatrixStateSpace`; ``w0``, ``compliance``: shape (g, N), per wheel)."""

    positions: np.ndarray = None
    """Wheel positions, m, shape (N,)."""
    transitions: tuple = ()
    """Loads where the zone layout changes, N."""

    @classmethod
    def from_document(cls, doc):
        grid = doc["grid"]
        zero = np.zeros((len(doc["positions"]),) * 2)
        return cls(doc["pad"], np.array([g["load"] for g in grid], dtype=float),
                   np.array(doc["origins"], dtype=float),
                   tuple(MatrixStateSpace.from_dict({"D": zero, **g}) for g in grid),
                   np.array([g["static_deflection"] for g in grid], dtype=float),
                   np.array([g["static_compliance"] for g in grid], dtype=float),
                   np.array(doc["positions"], dtype=float),
                   tuple(doc.get("transition_loads", ())))

    def static_deflection(self, F):
        """``w0_p(F)`` (m), shape ``F.shape + (N,)``."""
        return np.stack([_hermite(self.loads, self.w0[:, p], self.compliance[:, p], F)
                         for p in range(self.w0.shape[1])], axis=-1)


def bogie_dense_check(params, fits, loads=None, n=120, per_transition=12):
    """Blend against the analytical matrix and the multi-wheel equilibrium at many common
    loads (``n`` uniform plus ``per_transition`` geometric ones, 0.01 N–3 kN, above each
    layout change): JSON-ready record of the errors and the exact passivity verdicts."""
    if loads is None:
        lo, hi = fits.load_range
        extra = [t + np.geomspace(0.01, 3000.0, per_transition) for t in fits.transitions]
        loads = np.concatenate([np.linspace(lo, hi, n), *extra])
        loads = np.unique(loads[(loads >= lo) & (loads <= hi)])
    rec = {"load": [], "max_rel_error_6_700": [], "static_rel_error": [], "passive": [],
           "passivity_margin": [], "stable": [], "order": [], "unresolved": []}
    for F in loads:
        try:
            eq = _eq(params, fits.pad, fits.positions, F)
        except ConvergenceError:  # a zone under 5 mm: no analytical reference here
            rec["unresolved"].append(float(F))
            continue
        m = fits.model(F)
        chk = matrix_passivity(m)
        rec["load"].append(float(F))
        rec["max_rel_error_6_700"].append(
            matrix_rel_error(m.freqresp(CHECK_F), _matrix(params, fits.pad, eq, CHECK_F)))
        rec["static_rel_error"].append(float(np.max(np.abs(fits.static_deflection(F) / eq.w0
                                                           - 1))))
        rec["passive"].append(bool(chk.passive))
        rec["passivity_margin"].append(float(chk.margin))
        rec["stable"].append(bool(np.all(m.poles.real < 0)))
        rec["order"].append(m.order)
    return summarise_check(rec)


def write_bogie_load_fits(params, doc):
    """Write ``models/load_fits/bogie_<layout>.json`` atomically; returns its path."""
    path = bogie_load_fits_path(params, doc["positions"])
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, doc)
    return path


def read_bogie_load_fits(params, positions):
    """Stored bogie load fits of wheels at ``positions`` (m); :class:`StaleFitError` if
    missing or stale (the rules of :func:`railtrack.statespace.fits.load_fit`)."""
    cmd = ("'railtrack fit --load-grid --write --positions "
           f"{','.join(f'{float(x):g}' for x in positions)}'")
    return _read_fit(params, bogie_load_fits_path(params, positions), cmd,
                     f" for wheels at {[float(x) for x in positions]} m")

