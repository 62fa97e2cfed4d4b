"""State-space fits of the causal receptance on a grid of static wheel loads (MODEL.md 8).

Per pad, the causal rail receptance is fitted (:func:`railtrack.statespace.siso.fit_receptance`)
at a grid of static loads from :data:`LOAD_MIN` up to the pad's applicability limit, and
the model at any load ``F`` in between is the positive blend of its two neighbours:

    α_F(s) = (1 - λ) α_j(s) + λ α_{j+1}(s),   F_j <= F <= F_{j+1},   0 <= λ <= 1,

a parallel connection (state dimension ``n_j + n_{j+1}``). Passivity of the blend, in two
lines: the mobility ``Y = s α`` is linear in α, so ``Re Y_F(iω) = (1 - λ) Re Y_j(iω) + λ Re
Y_{j+1}(iω) >= 0`` for all ω, and its poles are those of the two parts (all in Re s < 0), so
``Y_F`` is analytic in Re s >= 0: positive real. (``passivity`` checks it exactly anyway.)

Blend weight. Where a zone appears (transition loads ``F_t``: the middle zone when
``w(0)`` reaches ``w12``, the inner one at ``w23``) its length grows like
``sqrt(F - F_t)`` and the receptance with it, so linear weights in ``F`` would need a very
dense grid there. ``λ`` is linear in ``sqrt(F - o_j)`` instead, with the origin ``o_j`` of
interval j the highest transition load at or below ``F_j`` (0 below the first one: the
track is linear there, the receptance independent of the load). The grid contains the
transition loads and the parameter set's load and is refined by bisection (in that
coordinate) until the fitted blend is within :data:`BLEND_TOL` of the analytical causal
receptance at checkpoints inside every interval.

Static deflection: ``w0(F)`` is the cubic Hermite interpolant of the equilibrium's
``w0`` at the grid loads with the exact slopes ``dw0/dF = α(ω → 0)`` (the causal laws have
static factor 1, and the trilinear law is continuous, so the tangent compliance of the
linearised track is the derivative of the nonlinear static curve). Below the first
transition the foundation is linear: ``w0`` is linear in ``F``, so the interpolant is
exact there and extends exactly to loads below :data:`LOAD_MIN`.

Document ``models/load_fits/<pad>.json`` (JSON, SI units; what an FMU reads):

- ``railtrack`` ("load fits", the marker), ``format`` ("railtrack load fits 1"), ``pad``,
  ``parameter_digest``, ``fit_digest`` (what staleness is judged by), ``parameter_set``;
- ``load_min``, ``load_max`` (N): the served range (``static_load`` min/max);
  ``static_load``: the parameter set's load (a grid load); ``transition_loads`` (N);
- ``grid``: list over increasing loads of ``{load, A, B, C, D, order, static_deflection,
  static_compliance, zones, max_rel_error_6_700, max_rel_error_band, static_rel_error,
  passive, passivity_margin, passivity_enforced}`` (A, B, C, D as in ``models/fits``);
- ``origins`` (N, one per interval) and the rule in words (``blend``, ``static_curve``);
- ``dense_check``: the record of :func:`dense_check` at the time of writing.
"""
import math
from bisect import bisect_right
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from ..track.equilibrium import solve_equilibrium
from ..errors import ConvergenceError, ParameterError, number
from .fits import FIT_BAND, check_fit_outputs, load_fit, make_fit, write_fit
from ..outputs import MARKER, is_marked_json
from ..frequency.receptance import rail_receptance
from .siso import StateSpace, fit_receptance, passivity

__all__ = ["LOAD_MIN", "BLEND_TOL", "FORMAT", "load_fits_dir", "transition_loads",
           "load_limit", "make_load_fits", "load_fit_document", "write_load_fits",
           "read_load_fits", "LoadFits", "dense_check", "blend_weights", "is_load_fits_file",
           "check_load_fits_outputs", "refine_load_grid"]

LOAD_MIN = 20e3
"""Lightest load served, N: below an empty freight wagon's wheel (about 30–40 kN) with a
margin for dynamic unloading; the foundation is linear from about 35 kN down, so
nothing changes below it except ``w0``, which stays exact (linear)."""
BLEND_TOL = 0.004
"""Refinement target: max relative error of the fitted blend over 6–700 Hz."""
GRID_FIT_TARGET = 0.002
"""Fit target (6–700 Hz) at the grid loads other than the parameter set's load."""
FORMAT = "railtrack load fits 1"
CHECK_F = np.geomspace(6.0, 700.0, 300)
_CHECKPOINTS = (1 / 16, 1 / 2, 15 / 16)  # inside an interval, in the blend coordinate
_LOAD_STEP = 100.0  # N: the upper limit is floored to it


def load_fits_dir(params):
    """Folder of the load-grid fits of a parameter set: ``load_fits/`` beside its file."""
    return Path(params.source).parent / "load_fits"


_VARIANTS = {}


def _variant(params, pad):
    """The pad's :class:`~railtrack.track.parameters.TrackVariant`, built once per parameter set
    (its bilinear fits cost more than an equilibrium)."""
    key = (params.digest, params.source, str(pad))
    if key not in _VARIANTS:
        _VARIANTS[key] = params.variant(pad)
    return _VARIANTS[key]


def _equilibrium(params, pad, F):
    """``_equilibrium(params, pad, F)`` with the cached variant."""
    v = _variant(params, pad)
    return solve_equilibrium(v.law, params.EI, F, w_limit=v.w_limit)


def _w0(params, pad, F):
    """``w0`` (m) without the applicability check (for the root searches)."""
    return solve_equilibrium(_variant(params, pad).law, params.EI, F).w0


def transition_loads(params, pad):
    """Loads (N) at which the middle and the inner zone appear, increasing.

    The first is closed form (linear track: ``w(0) = Q/(8 EI β³) = w12``); the second
    solves ``w0(Q) = w23`` on the two-zone solution.
    """
    law = _variant(params, pad).law
    beta = (law.slopes[0] / (4 * params.EI)) ** 0.25
    f1 = 8 * params.EI * beta ** 3 * law.w12
    hi = f1 * 1.5
    while _w0(params, pad, hi) < law.w23:
        hi *= 1.5
    f2 = brentq(lambda F: _w0(params, pad, F) - law.w23, f1 * (1 + 1e-9), hi, xtol=1e-7,
                rtol=1e-14)
    return (float(f1), float(f2))


def load_limit(params, pad):
    """Largest load served, N: where ``w0`` reaches the applicability limit, floored to 100 N."""
    v = _variant(params, pad)
    hi = params.load
    while _w0(params, pad, hi) < v.w_limit:
        hi *= 1.25
    f = brentq(lambda F: _w0(params, pad, F) - v.w_limit, LOAD_MIN, hi, xtol=1e-3)
    return float(np.floor(f / _LOAD_STEP) * _LOAD_STEP)


def _origin(transitions, a):
    below = [t for t in transitions if t <= a * (1 + 1e-12)]
    return max(below) if below else 0.0


def blend_weights(loads, origins, F):
    """Interval index ``j`` and weight ``λ`` of the blend at load ``F`` (N).

    ``loads`` (g,) increasing grid, ``origins`` (g-1,) per interval;
    ``λ = (sqrt(F - o_j) - sqrt(F_j - o_j)) / (sqrt(F_{j+1} - o_j) - sqrt(F_j - o_j))``,
    clipped to [0, 1] outside the grid. Vectorised over ``F``.
    """
    if np.ndim(F) == 0:  # scalar fast path (the stepping loop)
        F = float(F)
        j = min(max(bisect_right(loads, F) - 1, 0), len(loads) - 2)
        o, a, b = float(origins[j]), float(loads[j]), float(loads[j + 1])
        ra, rb = math.sqrt(a - o), math.sqrt(b - o)
        lam = (math.sqrt(max(F - o, 0.0)) - ra) / (rb - ra)
        return j, min(max(lam, 0.0), 1.0)
    loads = np.asarray(loads, dtype=float)
    F = np.asarray(F, dtype=float)
    j = np.clip(np.searchsorted(loads, F, side="right") - 1, 0, loads.size - 2)
    o = np.asarray(origins, dtype=float)[j]
    a, b = loads[j], loads[j + 1]
    ra, rb = np.sqrt(a - o), np.sqrt(b - o)
    lam = (np.sqrt(np.maximum(F - o, 0.0)) - ra) / (rb - ra)
    return j, np.clip(lam, 0.0, 1.0)


def _hermite(loads, w0, slope, F):
    """Cubic Hermite interpolant of ``w0`` with slopes ``slope``; linear extension outside."""
    if np.ndim(F) == 0:  # scalar fast path (the stepping loop)
        F = float(F)
        if F < loads[0]:
            return float(w0[0] + slope[0] * (F - loads[0]))
        if F > loads[-1]:
            return float(w0[-1] + slope[-1] * (F - loads[-1]))
        j = min(bisect_right(loads, F) - 1, len(loads) - 2)
        a, h = float(loads[j]), float(loads[j + 1] - loads[j])
        t = (F - a) / h
        return float((2 * t ** 3 - 3 * t ** 2 + 1) * w0[j] + (t ** 3 - 2 * t ** 2 + t) * h * slope[j]
                     + (3 * t ** 2 - 2 * t ** 3) * w0[j + 1] + (t ** 3 - t ** 2) * h * slope[j + 1])
    F = np.asarray(F, dtype=float)
    j = np.clip(np.searchsorted(loads, F, side="right") - 1, 0, loads.size - 2)
    a, h = loads[j], loads[j + 1] - loads[j]
    t = (F - a) / h
    tc = np.clip(t, 0, 1)
    h00 = 2 * tc ** 3 - 3 * tc ** 2 + 1
    h10 = tc ** 3 - 2 * tc ** 2 + tc
    h01 = -2 * tc ** 3 + 3 * tc ** 2
    h11 = tc ** 3 - tc ** 2
    val = h00 * w0[j] + h10 * h * slope[j] + h01 * w0[j + 1] + h11 * h * slope[j + 1]
    below = F < loads[0]
    above = F > loads[-1]
    val = np.where(below, w0[0] + slope[0] * (F - loads[0]), val)
    val = np.where(above, w0[-1] + slope[-1] * (F - loads[-1]), val)
    return val


@dataclass(frozen=True)
class LoadFits:
    """The load-grid fits of one pad, ready to evaluate at any load in range."""

    pad: str
    loads: np.ndarray
    """Grid loads, N, shape (g,), increasing."""
    origins: np.ndarray
    """Blend-coordinate origin per interval, N, shape (g-1,)."""
    models: tuple
    """:class:`StateSpace` per grid load."""
    w0: np.ndarray
    """Static rail displacement at the grid loads, m, shape (g,)."""
    compliance: np.ndarray
    """``dw0/dF`` at the grid loads (analytical ``α(0)``), m/N, shape (g,)."""

    @classmethod
    def from_document(cls, doc):
        grid = doc["grid"]
        return cls(doc["pad"], np.array([g["load"] for g in grid], dtype=float),
                   np.array(doc["origins"], dtype=float),
                   tuple(StateSpace.from_dict(g) for g in grid),
                   np.array([g["static_deflection"] for g in grid], dtype=float),
                   np.array([g["static_compliance"] for g in grid], dtype=float))

    @property
    def load_range(self):
        return float(self.loads[0]), float(self.loads[-1])

    def check_load(self, F):
        F = number("static load", F, "N")
        lo, hi = self.load_range
        if not lo <= F <= hi:
            raise ParameterError(f"static load {F:.6g} N is outside the range of the load "
                                 f"fits of pad {self.pad!r}: allowed {lo:.6g} to {hi:.6g} N")
        return F

    def weights(self, F):
        """``(j, λ)``: the blend at ``F`` is ``(1 - λ) models[j] + λ models[j + 1]``."""
        j, lam = blend_weights(self.loads, self.origins, F)
        return int(j), float(lam)

    def model(self, F):
        """Blended :class:`StateSpace` at the load ``F`` (N): a parallel connection."""
        j, lam = self.weights(self.check_load(F))
        a, b = self.models[j], self.models[j + 1]
        if lam == 0.0:
            return a
        if lam == 1.0:
            return b
        n, m = a.order, b.order
        A = np.zeros((n + m, n + m))
        A[:n, :n], A[n:, n:] = a.A, b.A
        # states along B's first and C's last axis: one wheel and a bogie's matrix alike
        return type(a)(A, np.concatenate([a.B, b.B]),
                       np.concatenate([(1 - lam) * a.C, lam * b.C], axis=-1),
                       (1 - lam) * a.D + lam * b.D)

    def static_deflection(self, F):
        """``w0(F)`` (m), vectorised; linear extension outside the grid."""
        return _hermite(self.loads, self.w0, self.compliance, F)

    def static_compliance(self, F):
        """``dw0/dF`` (m/N) of the interpolant, vectorised (central difference of it)."""
        F = np.asarray(F, dtype=float)
        h = 1e-3 * np.maximum(F, 1.0)
        return (self.static_deflection(F + h) - self.static_deflection(F - h)) / (2 * h)


def _causal(params, pad, eq, f):
    return rail_receptance(params, pad, f, "causal", equilibrium=eq).alpha


_RECORD = ("max_rel_error_6_700", "max_rel_error_band", "static_rel_error", "passive",
           "passivity_margin", "passivity_enforced")


def _grid_point(params, pad, F, base=None):
    """Grid entry (JSON-ready) at the load ``F``: model, equilibrium, fit record.

    At the parameter set's load the model is ``base`` (a ``models/fits`` document, so
    that the blend there is exactly today's fixed-load model) or, without it, the same
    fit :func:`railtrack.statespace.fits.make_fit` makes.
    """
    eq = _equilibrium(params, pad, F)
    if F == params.load:
        if base is None:
            from .fits import fit_document
            fit, eq = make_fit(params, pad)
            base = fit_document(params, pad, fit, eq)
        entry = StateSpace.from_dict(base).to_dict()
        entry.update({k: base[k] for k in _RECORD})
    else:
        fit = fit_receptance(lambda f: _causal(params, pad, eq, f), FIT_BAND,
                             target_core=GRID_FIT_TARGET)
        entry = fit.model.to_dict()
        entry.update(zip(_RECORD, (fit.max_rel_error_6_700, fit.max_rel_error_band,
                                   fit.static_rel_error, fit.passivity.passive,
                                   fit.passivity.margin, fit.enforced)))
    comp = float(_causal(params, pad, eq, np.array([1e-6]))[0].real)
    w0 = base["static_deflection"] if F == params.load else eq.w0  # the same as today's
    entry.update({"load": float(F), "order": len(entry["A"]), "static_deflection": w0,
                  "static_compliance": comp, "zones": eq.n_active})
    return entry


def _blend_error(ea, eb, lam, alpha):
    resp = ((1 - lam) * StateSpace.from_dict(ea).freqresp(CHECK_F)
            + lam * StateSpace.from_dict(eb).freqresp(CHECK_F))
    return float(np.max(np.abs(resp / alpha - 1)))


def refine_load_grid(loads, points, transitions, reference, grid_point, blend_error, tol, *,
                     what="load fits", max_points=200, skip_unresolved=False,
                     min_interval=None, midpoints=None, progress=None):
    """Bisect the intervals of a load grid until the blend meets ``tol`` at checkpoints.

    The refinement loop of the one-wheel (:func:`make_load_fits`) and the bogie
    (:func:`railtrack.statespace.bogieloadfits.make_bogie_load_fits`) load fits. Interval
    ``[a, b]`` with origin ``o`` (the highest transition load at or below ``a``) is checked
    at the blend weights x = 1/16, 1/2 and 15/16, i.e. at the loads ``o + (sqrt(a - o) +
    x (sqrt(b - o) - sqrt(a - o)))^2``; while the error there exceeds ``tol``, a grid load
    is inserted at the midpoint in ``sqrt(F - o)``.

    Parameters
    ----------
    loads : sequence of float
        Initial grid loads, N, increasing.
    points : dict
        Grid entry per load of ``loads`` (JSON-ready, what ``blend_error`` takes).
    transitions : sequence of float
        Transition loads, N: the origin of an interval is the highest one at or below
        its lower end (0 without one).
    reference : callable
        ``reference(F)``: the analytical receptance at the load ``F`` (N) over
        :data:`CHECK_F`, what ``blend_error`` compares with.
    grid_point : callable
        ``grid_point(F)``: a new grid entry at the load ``F`` (N).
    blend_error : callable
        ``blend_error(entry_a, entry_b, lam, alpha)``: error of the blend with weight
        ``lam`` against ``alpha`` (dimensionless).
    tol : float
        Target of ``blend_error`` (dimensionless).
    what : str
        Name of the fits in the :class:`ConvergenceError` raised past ``max_points``.
    max_points : int
        Most grid loads allowed.
    skip_unresolved : bool
        Skip a checkpoint whose ``reference`` raises :class:`ConvergenceError` (a load
        the equilibrium solver does not resolve) instead of raising it.
    min_interval : float, optional
        N: an interval shorter than this that fails ``tol`` is not split but recorded as
        unrefined.
    midpoints : sequence of float, optional
        Blend weights at which a new grid load is tried in turn, the next one when
        ``grid_point`` raises :class:`ConvergenceError`; an interval where all fail is
        recorded as unrefined. Default: only the midpoint, errors raised.
    progress : callable, optional
        Called with a line per interval split.

    Returns
    -------
    loads : list of float
        The refined grid loads, N, increasing.
    points : dict
        Grid entry per load of ``loads``.
    unrefined : list
        ``[a, b, error]`` of the intervals left above ``tol`` (N, N, dimensionless).
    """
    loads, points, unrefined = list(loads), dict(points), []
    i = 0
    while i < len(loads) - 1:
        a, b = loads[i], loads[i + 1]
        o = _origin(transitions, a)
        ra, rb = np.sqrt(a - o), np.sqrt(b - o)
        worst = 0.0
        for x in _CHECKPOINTS:
            F = o + (ra + x * (rb - ra)) ** 2
            try:
                alpha = reference(F)
            except ConvergenceError:  # zones under 5 mm: no reference this close
                if not skip_unresolved:
                    raise
                continue
            worst = max(worst, blend_error(points[a], points[b], x, alpha))
            if worst > tol:
                break
        if worst > tol and min_interval is not None and b - a < min_interval:
            unrefined.append([a, b, worst])
            worst = 0.0
        if worst > tol:
            if len(loads) >= max_points:
                raise ConvergenceError(f"{what}: more than {max_points} grid loads "
                                       f"needed for a blend error of {tol:g}")
            mid = float(o + ((ra + rb) / 2) ** 2)
            if progress:
                progress(f"  [{a:.7g}, {b:.7g}] N: blend error {worst:.2e}; adding {mid:.7g} N")
            if midpoints is None:
                points[mid] = grid_point(mid)
            else:
                for x in midpoints:  # a load the equilibrium solver resolves
                    mid = float(o + (ra + x * (rb - ra)) ** 2)
                    try:
                        points[mid] = grid_point(mid)
                        break
                    except ConvergenceError:
                        continue
                else:
                    unrefined.append([a, b, worst])
                    i += 1
                    continue
            loads.insert(i + 1, mid)
        else:
            i += 1
    return loads, points, unrefined


def make_load_fits(params, pad, tol=BLEND_TOL, base=None, progress=None, max_points=200,
                   check_loads=None):
    """Grid fits of one pad, refined until the blend meets ``tol``; returns the document.

    ``base``: the pad's fixed-load fit document (``models/fits/<pad>.json``), used as the
    grid model at the parameter set's load. ``check_loads``: loads (N) of the recorded
    dense check (default :func:`dense_loads`).
    """
    lo, hi = LOAD_MIN, load_limit(params, pad)
    trans = [t for t in transition_loads(params, pad) if lo < t < hi]
    loads = sorted({lo, hi, float(params.load), *trans})
    pts = {F: _grid_point(params, pad, F, base) for F in loads}
    loads, pts, _ = refine_load_grid(
        loads, pts, trans, lambda F: _causal(params, pad, _equilibrium(params, pad, F), CHECK_F),
        lambda F: _grid_point(params, pad, F, base), _blend_error, tol,
        what=f"load fits of pad {pad!r}", max_points=max_points)
    if progress:
        progress(f"{pad}: {len(loads)} grid loads {lo:.6g}-{hi:.6g} N")
    doc = {
        MARKER: "load fits", "format": FORMAT, "pad": pad, "load_min": lo, "load_max": hi,
        "static_load": params.load, "transition_loads": trans,
        "origins": [_origin(trans, a) for a in loads[:-1]],
        "blend": "between grid loads F_j <= F <= F_j+1: (1 - lam) model_j + lam model_j+1 "
                 "(parallel connection), lam = (sqrt(F - o_j) - sqrt(F_j - o_j)) / "
                 "(sqrt(F_j+1 - o_j) - sqrt(F_j - o_j)), o_j = origins[j]",
        "static_curve": "w0(F): cubic Hermite in F through (load, static_deflection) with "
                        "slopes static_compliance (dw0/dF, m/N); linear outside the grid",
        "grid": [pts[F] for F in loads], "band": list(FIT_BAND), "blend_tolerance": tol,
        "damping": "causal (generalised Maxwell, models/causal.json)",
        "parameter_digest": params.digest, "fit_digest": params.fit_digest,
        "parameter_set": params.name,
        "units": {"input": "N", "output": "m", "A": "1/s", "load": "N"},
    }
    doc["dense_check"] = dense_check(params, pad, LoadFits.from_document(doc), check_loads)
    return doc


def dense_loads(fits, n=200, per_transition=30, transitions=()):
    """Check loads: ``n`` uniform over the range plus ``per_transition`` geometric ones
    (0.01 N to 3 kN) above each transition load, sorted."""
    lo, hi = fits.load_range
    extra = [t + np.geomspace(0.01, 3000.0, per_transition) for t in transitions]
    F = np.concatenate([np.linspace(lo, hi, n), *extra])
    return np.unique(F[(F >= lo) & (F <= hi)])


def dense_check(params, pad, fits, loads=None):
    """Blend against the analytical causal receptance and ``equilibrium`` at many loads.

    Returns a JSON-ready record: the loads checked, the max relative receptance error
    over 6–700 Hz per load, the static-deflection error per load, the exact passivity
    verdict and margin of each blend, and their extremes.
    """
    if loads is None:
        loads = dense_loads(fits, transitions=transition_loads(params, pad))
    rec = {"load": [], "max_rel_error_6_700": [], "static_rel_error": [],
           "passive": [], "passivity_margin": [], "stable": [], "order": []}
    for F in loads:
        eq = _equilibrium(params, pad, F)
        alpha = _causal(params, pad, eq, CHECK_F)
        m = fits.model(F)
        chk = passivity(m)
        rec["load"].append(float(F))
        rec["max_rel_error_6_700"].append(float(np.max(np.abs(m.freqresp(CHECK_F) / alpha - 1))))
        rec["static_rel_error"].append(float(abs(fits.static_deflection(F) / eq.w0 - 1)))
        rec["passive"].append(bool(chk.passive))
        rec["passivity_margin"].append(chk.margin)
        rec["stable"].append(bool(np.all(m.poles.real < 0)))
        rec["order"].append(m.order)
    return summarise_check(rec)


def summarise_check(rec):
    """A dense-check record (lists per load) with its extremes added (one wheel or a bogie)."""
    rec.update({"n_loads": len(rec["load"]),
                "worst_rel_error_6_700": max(rec["max_rel_error_6_700"]),
                "worst_static_rel_error": max(rec["static_rel_error"]),
                "all_passive": all(rec["passive"]), "all_stable": all(rec["stable"]),
                "min_passivity_margin": min(rec["passivity_margin"]),
                "max_order": max(rec["order"])})
    return rec


def load_fit_document(doc):
    """Summary of a load-fits document (the ``load_fits`` key of ``railtrack fit``)."""
    chk = doc["dense_check"]
    return {"grid_loads": len(doc["grid"]), "load_min": doc["load_min"],
            "load_max": doc["load_max"], "transition_loads": doc["transition_loads"],
            "max_order": max(g["order"] for g in doc["grid"]),
            "dense_loads": chk["n_loads"],
            "dense_max_rel_error_6_700": chk["worst_rel_error_6_700"],
            "dense_max_static_rel_error": chk["worst_static_rel_error"],
            "dense_all_passive": chk["all_passive"],
            "dense_min_passivity_margin": chk["min_passivity_margin"]}


def is_load_fits_file(path):
    """True if ``path`` is a load-fits document railtrack wrote."""
    return is_marked_json(path, "load fits")


def check_load_fits_outputs(params, pads):
    """The files ``fit --all --write`` will write here, checked before any fitting."""
    return check_fit_outputs(params, pads, load_fits_dir(params), is_load_fits_file)


def write_load_fits(params, pad, doc):
    """Write ``models/load_fits/<pad>.json`` atomically; returns its path."""
    return write_fit(params, pad, doc, load_fits_dir(params))


def read_load_fits(params, pad):
    """Stored load-fits document; :class:`StaleFitError` if missing or stale (the rules of
    :func:`railtrack.statespace.fits.load_fit`: track values or causal laws changed)."""
    return load_fit(params, pad, load_fits_dir(params))
