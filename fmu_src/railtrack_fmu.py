"""RailTrack: the track under one wheel as an FMI 2.0 co-simulation slave (PythonFMU).

Input ``contact_force`` (N, total compressive wheel-rail force); outputs
``rail_displacement`` (m, total: static deflection plus the dynamic part, positive
downward) and ``rail_velocity`` (m/s). The dynamic rail displacement is a state-space
model of the causal rail receptance of the chosen pad, linearised about the static load.

Any static load (one wheel): the host sets ``static_load`` before initialisation anywhere
in the served range (the load fits' ``load_min`` to the pad's ``load_max``; the model
description's min/max are the range every pad serves). The dynamic model at load ``F`` is
the positive blend ``(1 - λ) α_j + λ α_{j+1}`` of the two neighbouring grid fits
(``railtrack_load_fits/<pad>.json``), a parallel connection; ``λ`` is linear in
``sqrt(F - o_j)`` (``o_j`` the document's ``origins``); ``static_deflection`` is the cubic
Hermite interpolant of the grid's ``w0`` with the exact slopes. At a grid load (the
parameter set's load among them) only one model has weight: there the FMU is the fixed-load
fit. ``contact_force`` starts at ``static_load`` unless the host set it before
initialisation. ``load_filter_frequency`` > 0 (Hz): load-scheduled run (MODEL.md 8): a
critically damped filter ``F̄`` of the force at that corner, every grid model driven by
``F − F̄``, output ``w0(F̄) + Σ λ_i(F̄) y_i``; a filtered load beyond the served range clamps
the weights to the end model (warning logged once). Multi-port FMUs (N >= 2 wheels) built
with the bogie's load grid (``railtrack_load_fits/bogie.json``) serve any common static
load of its range the same way (every wheel at ``static_load``; per-wheel
``static_deflection[j]`` from the grid's per-wheel curves), and per-wheel loads
``static_load[j]`` within ±25 % of their mean (:meth:`_LoadGrid.track_at`: the dynamics of
the common load at the mean, per-wheel static deflections); without it, the parameter set's
load only.

Over a step the force is the Taylor cubic about the step start
``F(t0 + τ) = F + Ḟ τ + F̈ τ²/2 + F⃛ τ³/6``: ``contact_force`` and the inputs
``contact_force_rate``, ``contact_force_rate2``, ``contact_force_rate3`` (start 0: a force
held over the step). The response to it is exact for the model (closed form per eigenvalue;
the scheduled run: augmented matrix exponential); ``rail_velocity`` at the step end
includes the direct term of the force at the end, ``F(t0 + h)``.

Self-contained at run time: needs numpy only (the scheduled run also scipy); the fits travel
in the FMU's resources (``railtrack_fits/*.json``, ``railtrack_load_fits/*.json``, written
by ``build_fmu.py``). It never imports railtrack.

Bad input (non-finite force, a step size <= 0, a step that does not start where the
previous one ended) refuses the step: pythonfmu reports a refused step as fmi2Discard,
with the reason logged at status error. PythonFMU turns every Python exception into
fmi2Fatal (its only status other than OK and discard), so the other rules are kept as far
as it allows: an unknown pad, a static load outside the served range, a load
filter frequency outside 0–20 Hz, a non-finite start value or a missing/corrupt fit resource
raises in exitInitializationMode (fmi2Fatal, reason logged: the host stops); a fixed
parameter set after initialisation and an unknown value reference are refused with the
reason logged at status error but fmi2OK (the value is kept; an unknown Real reads as NaN,
an Integer 0, a Boolean false, a String empty). fmi2DoStep before exit-initialisation or
after terminate is a discard, as in the native FMUs. Where PythonFMU 0.7 itself fails a
host (a class per instance kept, references dropped twice after a Python exception, its
interpreter state released twice at exit), see ``railtrack_fmu_entry.py``,
:func:`_keep_alive` and :func:`_release_at_exit`.
"""
import atexit
import ctypes
import hashlib
import json
import math
import os
import sys
from bisect import bisect_right
from pathlib import Path

import numpy as np
from pythonfmu import (Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real,
                       String)
from pythonfmu.enums import Fmi2Initial, Fmi2Status

PADS = ("soft", "medium", "stiff")
FIT_FOLDER = "railtrack_fits"
LOAD_FIT_FOLDER = "railtrack_load_fits"  # one compact load-grid document per pad
CACHE_SIZE = 32  # step sizes whose (Φ, Γ) are kept
DECAYED = -700.0  # Re(λh) below which e^{λh} (< 1e-304) is 0 to double precision
BLEND_CACHE = 8  # blended models kept (one per static load in use)
MESSAGES = 64  # distinct log texts kept: pythonfmu 0.7 keeps a reference to every text logged
FILTER_MAX = 20.0  # Hz: load_filter_frequency's max (well below the 44 Hz resonance)
SHARED_MAX = 32  # fit resources kept parsed per process (shared by the instances)
_ERROR_CATEGORY = "logStatusError"
_WARNING_CATEGORY = "logStatusWarning"

_IN, _OUT = Fmi2Causality.input, Fmi2Causality.output
_PAR, _CALC = Fmi2Causality.parameter, Fmi2Causality.calculatedParameter
_CONT, _FIXED = Fmi2Variability.continuous, Fmi2Variability.fixed
# (type, name, causality, variability, description); units, min and max are added by
# build_fmu.py; value references are the positions in this table
VARIABLES = (
    (Real, "contact_force", _IN, _CONT,
     "total compressive wheel-rail contact force [N]; unless set before initialisation it "
     "starts at static_load (at rest in equilibrium)"),
    (Real, "rail_displacement", _OUT, _CONT,
     "total rail displacement at the contact, static + dynamic, positive downward [m]"),
    (Real, "rail_velocity", _OUT, _CONT, "rail velocity at the contact, positive downward [m/s]"),
    (String, "pad", _PAR, _FIXED, "rail-pad characteristic: soft, medium or stiff"),
    (Real, "static_load", _PAR, _FIXED,
     "static wheel load the track is linearised about, set before initialisation within "
     "min..max [N]"),
    (Real, "static_deflection", _CALC, _FIXED, "static rail deflection under static_load [m]"),
    (Real, "fit_band_low", _CALC, _FIXED, "lower end of the fitted band [Hz]"),
    (Real, "fit_band_high", _CALC, _FIXED, "upper end of the fitted band [Hz]"),
    (Integer, "fit_order", _CALC, _FIXED, "order of the state-space model at static_load"),
    (String, "damping_law", _CALC, _FIXED, "damping law of the fitted track"),
    (Real, "contact_force_rate", _IN, _CONT,
     "first derivative of contact_force at the step start (Taylor cubic over the step) [N/s]"),
    (Real, "contact_force_rate2", _IN, _CONT,
     "second derivative of contact_force at the step start [N/s2]"),
    (Real, "contact_force_rate3", _IN, _CONT,
     "third derivative of contact_force at the step start [N/s3]"),
)
# one wheel only, value reference 13
LOAD_FILTER = (Real, "load_filter_frequency", _PAR, _FIXED,
               "corner frequency of the load filter [Hz]: 0 = the model at static_load; "
               "> 0 = load-scheduled (the model follows the filtered contact force)")
VR_FORCE = 0
VR_OUTPUTS = [1, 2]  # rail_displacement, rail_velocity
VR_CUBIC = [0, 10, 11, 12]  # contact_force and its three derivatives at the step start
BOGIE_FIT = "bogie.json"  # a multi-port FMU carries this one fit (its pad only)
WHEEL_LOAD_VRS = "wheel_loads.json"  # and the value references of its static_load[j]
# port variables (name stem, causality, description); port j of N >= 2 is "stem[j]"
PORT_FLOWS = ("contact_force", "rail_displacement", "rail_velocity", "contact_force_rate",
              "contact_force_rate2", "contact_force_rate3")
PORT_EXTRA = (
    ("wheel_position", "position of the wheel along the rail, wheel 1 at 0, the train "
     "runs towards +x [m]"),
    ("static_deflection", "static rail deflection at the wheel under every wheel's "
     "static_load [m]"),
)
SPREAD_MAX = 0.25  # per-wheel static loads: each within ±25 % of their mean
WHEEL_LOAD = ("static_load", "static load of this wheel [N], set before initialisation; 0 "
              "(start): the common static_load; the wheels' loads within ±25 % of their mean")


def port_variables(n_ports):
    """The variable table for ``n_ports`` wheels: (type, name, causality, variability,
    description), value references = positions in the table.

    One port: :data:`VARIABLES` (value references 0..12) and :data:`LOAD_FILTER` (13).
    N >= 2: the same 13 rows with port 1's flow variables renamed ``contact_force[1]``, ...
    (same value references 0, 1, 2, 10, 11, 12), then ``wheel_position[j]`` and
    ``static_deflection[j]`` for j = 1..N (13 .. 12 + 2N), then for j = 2..N the six
    flow variables ``contact_force[j]``, ``rail_displacement[j]``, ``rail_velocity[j]``,
    ``contact_force_rate[j]``, ``_rate2[j]``, ``_rate3[j]`` (6 each, in that order), then
    the parameters ``static_load[j]`` for j = 1..N (per-wheel loads) and
    ``load_filter_frequency``, added last; a build gives them the native FMUs' value
    references, after their states, in ``railtrack_fits/wheel_loads.json``.
    """
    if n_ports == 1:
        return list(VARIABLES) + [LOAD_FILTER]
    rows = [(k, f"{n}[1]" if n in PORT_FLOWS else n, c, v, d) for k, n, c, v, d in VARIABLES]
    for stem, text in PORT_EXTRA:
        rows += [(Real, f"{stem}[{j}]", _CALC, _FIXED, f"wheel {j}: {text}")
                 for j in range(1, n_ports + 1)]
    first = {n: r for n, r in zip(PORT_FLOWS, (VARIABLES[0], VARIABLES[1], VARIABLES[2],
                                               VARIABLES[10], VARIABLES[11], VARIABLES[12]))}
    for j in range(2, n_ports + 1):
        rows += [(k, f"{n}[{j}]", c, v, f"wheel {j}: {d}") for n, (k, _, c, v, d) in first.items()]
    rows += [(Real, f"{WHEEL_LOAD[0]}[{j}]", _PAR, _FIXED, f"wheel {j}: {WHEEL_LOAD[1]}")
             for j in range(1, n_ports + 1)]
    return rows + [(*LOAD_FILTER[:4], LOAD_FILTER[4] + " force (each wheel its own)")]


def port_value_references(n_ports):
    """Value references per port: ``{stem: [vr of port 1, ..., port N]}`` for the six
    flow variables (and, N >= 2, ``wheel_position``, ``static_deflection``)."""
    rows = port_variables(n_ports)
    vr = {r[1]: k for k, r in enumerate(rows)}
    if n_ports == 1:
        return {n: [vr[n]] for n in PORT_FLOWS}
    return {n: [vr[f"{n}[{j}]"] for j in range(1, n_ports + 1)]
            for n in PORT_FLOWS + tuple(e[0] for e in PORT_EXTRA)}


SERIES_BELOW = 2.0  # |λh| under which γ_j is summed as a series (the recursion cancels)


class _Track:
    """One model with N ports (N = 1: one wheel; N >= 2: a bogie's receptance matrix,
    ``B`` (n, N), ``C`` (N, n), ``positions`` and per-wheel ``static_deflection``): modal
    data for exact stepping with numpy only."""

    def __init__(self, doc):
        A = np.asarray(doc["A"], dtype=float)
        n = A.shape[0]
        B = np.asarray(doc["B"], dtype=float).reshape(n, -1)
        N = B.shape[1]
        C = np.asarray(doc["C"], dtype=float).reshape(N, n)
        w0 = np.asarray(doc["static_deflection"], dtype=float).reshape(-1)
        if w0.size == 1:
            w0 = np.repeat(w0, N)
        positions = np.asarray(doc.get("positions", [0.0] * N), dtype=float)
        static_load = float(doc["static_load"])
        if (A.shape != (n, n) or w0.size != N or positions.size != N
                or not all(np.all(np.isfinite(a)) for a in (A, B, C, w0))
                or not math.isfinite(static_load)):
            raise ValueError("A, B, C shapes or values are not a valid fit")
        lam, V = np.linalg.eig(A)
        self.pad = doc.get("pad")
        self._setup(A, B, C, lam, V, np.linalg.inv(V), w0, static_load,
                    tuple(float(b) for b in doc["band"]), int(doc["order"]),
                    str(doc["damping"]), positions)

    def _setup(self, A, B, C, lam, V, Vinv, w0, static_load, band, order, damping,
               positions):
        self.A, self.B, self.C, self.N = A, B, C, B.shape[1]
        self.CA = C @ A
        self.CB = C @ B  # (N, N) direct feed-through of the force to the velocity
        self.cb = float(self.CB[0, 0])  # N = 1: the same as a number
        self.outputs = np.vstack([C, self.CA])  # (w - w0, w' - CB ΔF) = outputs @ x
        self.w0, self.static_load, self.positions = w0, static_load, positions
        self.w00 = float(w0[0])  # N = 1: a Python float (the outputs stay plain floats)
        self.band, self.order, self.damping = band, order, damping
        self._lam, self._V, self._Vinv = lam, V, Vinv
        self._VinvB = Vinv @ B

    @classmethod
    def placeholder(cls):
        """A one-state stand-in so that an instance whose fits failed to load still answers."""
        return cls({"A": [[-1.0]], "B": [[1.0]], "C": [[0.0]], "static_load": 0.0,
                    "static_deflection": 0.0, "band": [0.0, 0.0], "order": 1,
                    "damping": "none (fit resources missing)"})

    @classmethod
    def parallel(cls, a, b, lam, static_load, w0):
        """The blend ``(1 - lam) a + lam b`` of two N-port models: state (x_a, x_b),
        modal data from each part's own eigendecomposition (the parts' poles nearly
        coincide: one eigendecomposition of the whole could mix them)."""
        n, m = a.order, b.order
        A = np.zeros((n + m, n + m))
        A[:n, :n], A[n:, n:] = a.A, b.A
        V = np.zeros((n + m, n + m), dtype=complex)
        V[:n, :n], V[n:, n:] = a._V, b._V
        Vinv = np.zeros_like(V)
        Vinv[:n, :n], Vinv[n:, n:] = a._Vinv, b._Vinv
        new = cls.__new__(cls)
        new.pad = a.pad
        new._setup(A, np.vstack([a.B, b.B]), np.hstack([(1 - lam) * a.C, lam * b.C]),
                   np.concatenate([a._lam, b._lam]), V, Vinv,
                   np.atleast_1d(np.asarray(w0, dtype=float)), float(static_load), a.band,
                   n + m, a.damping, a.positions)
        return new

    def hold(self, h):
        """Exact ``(Φ, Γ)`` of the cubic hold: ``x⁺ = Φ x + Γ (ΔF, Ḟ, F̈, F⃛)``.

        ``Φ = V e^{Λh} V⁻¹``; column j of ``Γ`` is ``V γ_j(Λ) V⁻¹ B`` with
        ``γ_j = ∫_0^h e^{λ(h−τ)} τ^j/j! dτ``: ``γ_0 = (e^{λh} − 1)/λ``,
        ``γ_j = (γ_{j−1} − h^j/j!)/λ``, or for small ``|λh|`` the series
        ``γ_j = h^{j+1} Σ_i (λh)^i/(i + j + 1)!``, which does not cancel.
        """
        h = np.float64(h)  # a very long step: h**4 is inf (Python floats raise OverflowError)
        n, N = self.B.shape
        with np.errstate(over="ignore", invalid="ignore"):
            z = self._lam * h
            # e^z below 1e-304 is 0 (its phase, cos(Im z), is NaN once Im z overflows)
            e = np.where(z.real < DECAYED, 0.0, np.exp(np.where(z.real < DECAYED, 0.0, z)))
            return self._hold(z, e, h, n, N)

    def _hold(self, z, e, h, n, N):
        gam = np.empty((4, z.size), dtype=complex)
        small = np.abs(z) < SERIES_BELOW
        zs = z[small]
        for j in range(4):
            series = np.zeros(zs.size, dtype=complex)
            term = np.full(zs.size, 1.0 / math.factorial(j + 1), dtype=complex)
            for i in range(40):  # |z| < 2: 2^40/40! is below rounding
                series += term
                term = term * zs / (i + j + 2)
            big = ((e[~small] - 1) / self._lam[~small] if j == 0 else
                   (gam[j - 1, ~small] - h ** j / math.factorial(j)) / self._lam[~small])
            gam[j, small] = h ** (j + 1) * series
            gam[j, ~small] = big
        Phi = ((self._V * e) @ self._Vinv).real
        # column j N + k: response to the j-th Taylor coefficient of the force at port k
        M = (gam[:, :, None] * self._VinvB[None]).transpose(1, 0, 2).reshape(n, 4 * N)
        Gam = (self._V @ M).real
        return np.ascontiguousarray(Phi), np.ascontiguousarray(Gam)


class _LoadGrid:
    """The load-grid fits of one pad (one wheel): blend weights, static curve, blended
    models (the grid models are decomposed on first use)."""

    def __init__(self, doc):
        grid = doc["grid"]
        self.pad = str(doc.get("pad"))
        self.loads = [float(g["load"]) for g in grid]
        self.origins = [float(o) for o in doc["origins"]]
        # per port (a bogie's grid: lists over the wheels, every wheel at the grid load)
        self.w0s = [[float(w) for w in np.atleast_1d(g["static_deflection"])] for g in grid]
        self.slopes = [[float(c) for c in np.atleast_1d(g["static_compliance"])] for g in grid]
        self.n_ports = len(self.w0s[0])
        self.positions = [float(x) for x in doc.get("positions", [0.0] * self.n_ports)]
        self.w0, self.slope = [w[0] for w in self.w0s], [c[0] for c in self.slopes]
        self.load_min, self.load_max = float(doc["load_min"]), float(doc["load_max"])
        self.band, self.damping = [float(b) for b in doc["band"]], str(doc["damping"])
        values = (self.loads + self.origins + sum(self.w0s, []) + sum(self.slopes, [])
                  + [self.load_min, self.load_max])
        if (any(len(w) != self.n_ports for w in self.w0s + self.slopes)
                or len(self.positions) != self.n_ports):
            raise ValueError("the load grid's per-wheel lists differ in length")
        if (len(self.loads) < 2 or len(self.origins) != len(self.loads) - 1
                or not all(math.isfinite(v) for v in values)
                or any(b <= a for a, b in zip(self.loads, self.loads[1:]))):
            raise ValueError("the load grid is not increasing or not finite")
        self._docs = grid
        self._models = [None] * len(grid)
        self._dcs = [None] * len(grid)  # static matrices of the grid models
        self._blends = {}
        self._scheduled = {}

    def model(self, i):
        """Grid model ``i`` as a :class:`_Track`."""
        if self._models[i] is None:
            g = self._docs[i]
            self._models[i] = _Track({"A": g["A"], "B": g["B"], "C": g["C"],
                                      "static_load": g["load"],
                                      "static_deflection": g["static_deflection"],
                                      "positions": self.positions,
                                      "band": self.band, "order": len(g["A"]),
                                      "damping": self.damping})
        return self._models[i]

    def weights(self, F):
        """``(j, λ)``: the blend at ``F`` (N) is ``(1 - λ) model j + λ model j+1``;
        ``λ = (sqrt(F - o_j) - sqrt(F_j - o_j)) / (sqrt(F_j+1 - o_j) - sqrt(F_j - o_j))``,
        clamped to [0, 1] outside the grid."""
        loads = self.loads
        j = min(max(bisect_right(loads, F) - 1, 0), len(loads) - 2)
        o = self.origins[j]
        ra, rb = math.sqrt(loads[j] - o), math.sqrt(loads[j + 1] - o)
        lam = (math.sqrt(max(F - o, 0.0)) - ra) / (rb - ra)
        return j, min(max(lam, 0.0), 1.0)

    def _interval(self, F):
        loads = self.loads
        j = min(bisect_right(loads, F) - 1, len(loads) - 2)
        h = loads[j + 1] - loads[j]
        return j, h, (F - loads[j]) / h

    def static_deflection(self, F, p=0):
        """``w0(F)`` (m) of port ``p``: cubic Hermite through the grid's ``w0`` with the
        exact slopes; linear outside the grid."""
        w, m = ((self.w0, self.slope) if p == 0 else
                ([x[p] for x in self.w0s], [x[p] for x in self.slopes]))
        if F < self.loads[0]:
            return w[0] + m[0] * (F - self.loads[0])
        if F > self.loads[-1]:
            return w[-1] + m[-1] * (F - self.loads[-1])
        j, h, t = self._interval(F)
        return ((2 * t ** 3 - 3 * t ** 2 + 1) * w[j] + (t ** 3 - 2 * t ** 2 + t) * h * m[j]
                + (3 * t ** 2 - 2 * t ** 3) * w[j + 1] + (t ** 3 - t ** 2) * h * m[j + 1])

    def static_compliance(self, F):
        """``dw0/dF`` (m/N) of the Hermite interpolant."""
        if F < self.loads[0]:
            return self.slope[0]
        if F > self.loads[-1]:
            return self.slope[-1]
        j, h, t = self._interval(F)
        w, m = self.w0, self.slope
        return ((6 * t ** 2 - 6 * t) * (w[j] - w[j + 1]) / h
                + (3 * t ** 2 - 4 * t + 1) * m[j] + (3 * t ** 2 - 2 * t) * m[j + 1])

    def static_matrix(self, F):
        """Static compliance matrix ``α(ω → 0)`` (m/N, N × N) of the blend at the common
        load ``F`` (N): the weighted grid models' ``-C A⁻¹ B``."""
        j, lam = self.weights(F)
        for i in (j, j + 1):
            if self._dcs[i] is None:
                m = self.model(i)
                self._dcs[i] = -m.C @ np.linalg.solve(m.A, m.B)
        return (1 - lam) * self._dcs[j] + lam * self._dcs[j + 1]

    def wheel_deflections(self, loads):
        """Static deflections (m, per wheel) under the per-wheel loads ``loads`` (N): wheel
        ``p``'s deflection with every wheel at its own load ``F_p`` (the static curve), plus
        the other wheels' load differences ``F_q − F_p`` through the transfer compliances,
        averaged between ``F_p`` and the mean load (trapezoid along the path from the common
        load ``F_p``: each wheel's own load sets the zones under it)."""
        L = np.asarray(loads, dtype=float)
        S_mean = self.static_matrix(float(L.mean()))
        return np.array([self.static_deflection(float(L[p]), p)
                         + 0.5 * (self.static_matrix(float(L[p]))[p] + S_mean[p]).dot(L - L[p])
                         for p in range(self.n_ports)])

    def track_at(self, loads):
        """The model under per-wheel static loads ``loads`` (N): the dynamics of the common
        load at their mean (:meth:`track`: passive and stable as every common-load blend),
        the static deflections of :meth:`wheel_deflections`, each port linearised about its
        own load. Equal loads: :meth:`track` itself."""
        key = tuple(float(x) for x in loads)
        if len(set(key)) == 1:
            return self.track(key[0])
        if key in self._blends:
            return self._blends[key]
        base = self.track(float(np.mean(key)))
        track = base.__class__.__new__(base.__class__)
        track.__dict__.update(base.__dict__)
        track.w0 = self.wheel_deflections(key)
        track.w00, track.static_load = float(track.w0[0]), np.array(key)
        if len(self._blends) >= BLEND_CACHE:
            self._blends.clear()
        self._blends[key] = track
        return track

    def track(self, F):
        """The model at the static load ``F`` (N, inside the range): the blend of its
        grid neighbours, one grid model at a grid load."""
        if F in self._blends:
            return self._blends[F]
        j, lam = self.weights(F)
        w0 = np.array([self.static_deflection(F, p) for p in range(self.n_ports)])
        if lam == 0.0 or lam == 1.0:
            base = self.model(j + int(lam))
            track = base.__class__.__new__(base.__class__)
            track.__dict__.update(base.__dict__)
            track.w0, track.w00, track.static_load = w0, float(w0[0]), float(F)
        else:
            track = _Track.parallel(self.model(j), self.model(j + 1), lam, F, w0)
        if len(self._blends) >= BLEND_CACHE:
            self._blends.clear()
        self._blends[F] = track
        return track

    def scheduled(self, f_filter):
        if f_filter not in self._scheduled:
            self._scheduled[f_filter] = _Scheduled(self, f_filter)
        return self._scheduled[f_filter]


class _Scheduled:
    """The load-scheduled track of one pad (MODEL.md 8): filter ``F̄'' = ω_c² (F − F̄) −
    2 ω_c F̄'`` and every grid model driven by ``F − F̄``; output
    ``w0(F̄) + (1 − λ) y_j + λ y_{j+1}`` with the weights at ``F̄``.

    N >= 2 ports (a bogie's grid): one filter per port, each wheel following its own force;
    every grid model driven by the ports' ``F_p − F̄_p``; the weights at the mean of the
    ``F̄_p`` and the per-wheel static deflections at the ``F̄_p``
    (:meth:`_LoadGrid.wheel_deflections`), as at fixed per-wheel loads. The filter state is
    ``(F̄_1, F̄_1', F̄_2, F̄_2', ...)``, the force polynomial ``(F_1..F_N, Ḟ_1..Ḟ_N, ...)``."""

    def __init__(self, grid, f_filter):
        self.grid = grid
        N = self.N = grid.n_ports
        wc = 2 * math.pi * f_filter
        self.Af = np.kron(np.eye(N), [[0.0, 1.0], [-wc ** 2, -2 * wc]])
        self.Bf = np.kron(np.eye(N), [[0.0], [wc ** 2]])  # (2N, N): the force at each port
        models = [grid.model(i) for i in range(len(grid.loads))]
        g, n = len(models), max(m.order for m in models)
        self.n = n
        self.A, self.B, self.C = np.zeros((g, n, n)), np.zeros((g, n, N)), np.zeros((g, N, n))
        for i, m in enumerate(models):
            k = m.order
            self.A[i, :k, :k], self.B[i, :k], self.C[i, :, :k] = m.A, m.B, m.C
        self.orders = [m.order for m in models]
        self._cache = {}

    def hold(self, h):
        """Exact maps of the cubic hold of the total forces ``(F, Ḟ, F̈, F⃛)`` (4N):
        ``(Φ_ff (2N,2N), Γ_f (2N,4N), Φ_xf (g,n,2N), Φ_xx (g,n,n), Γ_x (g,n,4N))`` from the
        matrix exponential of (filters, grid model i, input polynomial)."""
        pair = self._cache.get(h)
        if pair is not None:
            return pair
        from scipy.linalg import expm
        g, n = self.A.shape[:2]
        N = self.N
        f = 2 * N  # filter states, then the model's, then the polynomial's
        Pxf, Pxx, Gx = np.zeros((g, n, f)), np.zeros((g, n, n)), np.zeros((g, n, 4 * N))
        Pff = Gf = None
        for i, k in enumerate(self.orders):
            M = np.zeros((f + k + 4 * N, f + k + 4 * N))
            M[:f, :f], M[:f, f + k:f + k + N] = self.Af, self.Bf
            M[f:f + k, 0:f:2] = -self.B[i, :k]  # input of the grid model: F − F̄
            M[f:f + k, f:f + k] = self.A[i, :k, :k]
            M[f:f + k, f + k:f + k + N] = self.B[i, :k]
            # (F, Ḟ, F̈, F⃛)' = (Ḟ, F̈, F⃛, 0), per port
            M[f + k:f + k + 3 * N, f + k + N:] = np.eye(3 * N)
            E = expm(M * h)
            Pff, Gf = E[:f, :f], E[:f, f + k:]
            Pxf[i, :k], Pxx[i, :k, :k], Gx[i, :k] = E[f:f + k, :f], E[f:f + k, f:f + k], \
                E[f:f + k, f + k:]
        if len(self._cache) >= CACHE_SIZE:
            self._cache.clear()
        pair = self._cache[h] = (Pff, Gf, Pxf, Pxx, Gx)
        return pair

    def outputs(self, xf, X, force_end):
        """``[w_1..w_N, w'_1..w'_N]`` at the filter state ``xf`` and model states ``X``
        (g, n) under the forces ``force_end`` (N; one port: a number); ``w'`` leaves out
        the moving weights' term ``λ' y`` (and, N >= 2, uses the static matrix at the mean
        for the static curve's rate)."""
        grid = self.grid
        if self.N > 1:
            Fb, dFb = xf[0::2], xf[1::2]
            mean = float(np.mean(Fb))
            j, lam = grid.weights(mean)
            w = grid.wheel_deflections(Fb)
            vel = grid.static_matrix(mean).dot(dFb)
            u = np.asarray(force_end, dtype=float) - Fb
            for k, wt in ((0, 1 - lam), (1, lam)):
                c, x = self.C[j + k], X[j + k]
                w = w + wt * c.dot(x)
                vel = vel + wt * c.dot(self.A[j + k].dot(x) + self.B[j + k].dot(u))
            return w.tolist() + vel.tolist()
        j, lam = grid.weights(xf[0])
        c = self.C[j:j + 2, 0]
        x = X[j:j + 2]
        wts = (1 - lam, lam)
        dyn = wts[0] * float(c[0] @ x[0]) + wts[1] * float(c[1] @ x[1])
        u = force_end - xf[0]
        vel = grid.static_compliance(xf[0]) * xf[1]
        for k in range(2):
            vel += wts[k] * float(c[k] @ (self.A[j + k] @ x[k] + self.B[j + k, :, 0] * u))
        return [grid.static_deflection(xf[0]) + dyn, vel]


_SHARED = {}  # (resource name, digest of its bytes) -> its parsed model, for every instance


def _shared_model(path, make):
    """The model ``make(document)`` of the fit resource at ``path``, parsed once per process
    and per content: the models are never changed by an instance (each keeps its own state
    and step caches), so all instances share them. Parsing the three load grids on every
    instantiation cost 40 ms and left the heap fragmented (the resident size grew by
    ~20 kB per instantiate/free cycle)."""
    data = path.read_bytes()
    key = (path.name, make.__name__, hashlib.sha256(data).digest())
    model = _SHARED.get(key)
    if model is None:
        model = make(json.loads(data))
        if len(_SHARED) >= SHARED_MAX:
            _SHARED.clear()
        _SHARED[key] = model
    return model


def _keep_alive(*objects):
    """Add one reference to each object that no one owns.

    After a Python exception PythonFMU 0.7 drops its references to the slave instance, its
    class and its log queue, and drops them again in ``fmi2FreeInstance``: without the
    extra reference a host that frees the instance after the fmi2Fatal (as many do) frees
    them while in use and crashes later."""
    for obj in objects:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


_RELEASED = set()  # export libraries whose interpreter state is released at exit


def _release_at_exit(resources):
    """Have PythonFMU's export library (beside ``resources``) release its interpreter state
    when Python shuts down, before the process exits.

    On Linux PythonFMU 0.7 releases that state twice at exit: the library's static
    destructor frees it, then its unload hook releases the freed block again, which
    corrupts the heap ("free(): corrupted unsorted chunks", SIGABRT after the results are
    written). Released once before, the state is empty when both run, and neither touches
    freed memory. Python runs this at its shutdown (a Python host), or inside the
    interpreter's finalisation that the static destructor starts (a C host), both before
    the unload hook; later calls into PythonFMU would make a new state (none come then).
    """
    if not sys.platform.startswith("linux") or not resources:
        return
    for lib in sorted((Path(resources).parent / "binaries" / "linux64").glob("*.so")):
        lib = str(lib.resolve())
        if lib in _RELEASED:
            continue
        try:  # only a library this process has loaded, as it is
            release = ctypes.CDLL(lib, mode=os.RTLD_NOLOAD | os.RTLD_NOW).finalizePythonInterpreter
        except (OSError, AttributeError):
            continue
        release.argtypes, release.restype = [], None
        atexit.register(release)
        _RELEASED.add(lib)


class RailTrack(Fmi2Slave):
    author = "railtrack"
    description = ("Track under one wheel: UIC 60 rail on a nonhomogeneous two-layer "
                   "foundation (rail pad, sleeper mass, ballast), linearised about the static "
                   "wheel load the host sets (blend of load-grid fits); causal-damping "
                   "state-space fit of the rail receptance.")
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        _release_at_exit(self.resources)
        folder = Path(self.resources or ".")
        self._messages = {}
        self._warned = set()
        self._initialised = False
        self._terminated = False
        self._ready = False  # initialised, not terminated, the model selected (do_step)
        self._tracks, self._grids, self._load_error = {}, {}, None
        # a multi-port FMU carries one MIMO fit (bogie.json, N >= 2 ports, one pad)
        bogie = (folder / FIT_FOLDER / BOGIE_FIT).exists()
        # and, built from a stored bogie load grid, that grid (any common static load)
        names = ([f"{FIT_FOLDER}/{BOGIE_FIT}"]
                 + ([f"{LOAD_FIT_FOLDER}/{BOGIE_FIT}"]
                    if (folder / LOAD_FIT_FOLDER / BOGIE_FIT).exists() else []) if bogie else
                 [f"{FIT_FOLDER}/{p}.json" for p in PADS]
                 + [f"{LOAD_FIT_FOLDER}/{p}.json" for p in PADS])
        for name in names:  # a bad resource must not raise here: instantiation would be fatal
            try:
                pad = Path(name).stem
                if name.startswith(LOAD_FIT_FOLDER):
                    grid = _shared_model(folder / name, _LoadGrid)
                    self._grids[grid.pad if bogie else pad] = grid
                else:
                    track = _shared_model(folder / name, _Track)
                    self._tracks[track.pad or pad if bogie else pad] = track
            except Exception as exc:
                self._load_error = (f"fit resource {name} is missing or corrupt "
                                    f"({type(exc).__name__}: {exc}); rebuild the FMU")
                break
        if self._load_error:
            self._tracks, self._grids = {}, {}
        medium = (self._tracks.get("medium") or next(iter(self._tracks.values()), None)
                  or _Track.placeholder())
        self.n_ports = N = medium.N
        self.pad = "medium" if "medium" in self._tracks or not self._tracks else \
            next(iter(self._tracks))
        self.static_load = medium.static_load
        self.load_filter_frequency = 0.0
        self._loads = [0.0] * N  # static_load[j] (N >= 2): 0 = the common static_load
        # port values as flat lists: inputs (the ports' total forces, then their rates 1..3,
        # the host's per-step vector) and outputs (displacements, then velocities)
        self._uin = [medium.static_load] * N + [0.0] * (3 * N)
        self._out = medium.w0.tolist() + [0.0] * N
        self._force_set = False  # the host set a contact_force before initialisation
        self._w0, self._pos = medium.w0.copy(), medium.positions.copy()
        self.static_deflection = float(medium.w0[0])
        self.fit_band_low, self.fit_band_high = medium.band
        self.fit_order = medium.order
        self.damping_law = medium.damping
        self._time = 0.0
        self._x = np.zeros(medium.order + (4 if N == 1 else 0))  # as _select makes it
        self._active = None
        self._sched = None  # the _Scheduled track of a load-scheduled run
        self._xf = None  # its filter state (F̄, F̄')
        self._selected = None  # the _key() that _select last accepted
        self._cache = {}
        self._vrs = port_value_references(N)
        # the host's per-step vectors: the forces of all ports, then their rates 1..3
        self._vr_force = self._vrs["contact_force"]
        self._vr_cubic = (self._vrs["contact_force"] + self._vrs["contact_force_rate"]
                          + self._vrs["contact_force_rate2"] + self._vrs["contact_force_rate3"])
        self._vr_out = self._vrs["rail_displacement"] + self._vrs["rail_velocity"]

        rows = {"contact_force": 0, "contact_force_rate": 1, "contact_force_rate2": 2,
                "contact_force_rate3": 3}
        try:  # a multi-port build names the value references of its added parameters
            placed = {str(k): int(v) for k, v in json.loads(
                (folder / FIT_FOLDER / WHEEL_LOAD_VRS).read_text())["value_references"].items()}
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            placed = {}  # their places in port_variables
        for kind, name, causality, variability, description in port_variables(N):
            initial = (Fmi2Initial.calculated if causality in (
                Fmi2Causality.output, Fmi2Causality.calculatedParameter) else None)
            stem, _, idx = name.partition("[")
            j = int(idx[:-1]) - 1 if idx else 0
            getter = setter = None
            if stem in rows:
                k = rows[stem] * N + j
                getter = (lambda k=k: float(self._uin[k]))
                setter = (lambda v, k=k: self._set_input(k, v))
            elif stem == "rail_displacement":
                getter = (lambda j=j: float(self._out[j]))
            elif stem == "rail_velocity":
                getter = (lambda j=j: float(self._out[N + j]))
            elif stem == "wheel_position":
                getter = (lambda j=j: float(self._pos[j]))
            elif stem == "static_deflection" and idx:
                getter = (lambda j=j: float(self._w0[j]))
            elif stem == "static_load" and idx:
                getter = (lambda j=j: float(self._loads[j]))
                setter = (lambda v, j=j: self._loads.__setitem__(j, v))
            elif stem == "load_filter_frequency" and N > 1:
                getter = (lambda: float(self.load_filter_frequency))
                setter = (lambda v: setattr(self, "load_filter_frequency", v))
            if name in placed and N > 1:  # the native FMUs' value reference (after states)
                var = kind(name, causality=causality, variability=variability,
                           description=description, getter=getter, setter=setter)
                var.value_reference = placed[name]
                self.vars[placed[name]] = var
                continue
            self.register_variable(kind(name, causality=causality, variability=variability,
                                        initial=initial, description=description,
                                        getter=getter, setter=setter))

    def _set_input(self, k, value):
        self._uin[k] = value
        if k < self.n_ports and not self._initialised:
            self._force_set = True

    # --- set-up ----------------------------------------------------------------------------

    def _key(self):
        return (self.pad, self.static_load, self.load_filter_frequency, tuple(self._loads))

    def wheel_loads(self):
        """The static load of every wheel (N): ``static_load[j]``, or ``static_load`` where
        it is 0."""
        return [x if x != 0.0 else self.static_load for x in self._loads]

    def _check_wheel_loads(self, grid):
        """Why the per-wheel loads are not served, or None."""
        L = self.wheel_loads()
        for j, x in enumerate(L):
            if not (math.isfinite(x) and grid.load_min <= x <= grid.load_max):
                return (f"static_load[{j + 1}] = {x:.17g} N is outside the range this "
                        f"multi-port FMU serves: allowed {grid.load_min:.6g} to "
                        f"{grid.load_max:.6g} N (0: the common static_load)")
        mean = sum(L) / len(L)
        worst = max(range(len(L)), key=lambda j: abs(L[j] - mean))
        if abs(L[worst] - mean) > SPREAD_MAX * mean * (1 + 1e-12):
            return (f"static_load[{worst + 1}] = {L[worst]:.17g} N differs from the wheels' mean "
                    f"load {mean:.6g} N by {100 * abs(L[worst] / mean - 1):.4g} %: the "
                    f"per-wheel loads must lie within ±{100 * SPREAD_MAX:g} % of their mean "
                    f"(allowed {(1 - SPREAD_MAX) * mean:.6g} to {(1 + SPREAD_MAX) * mean:.6g} N)")
        return None

    def _select(self):
        """Activate the model of the chosen pad, static load and load filter; returns an
        error message or None."""
        key = self._key()
        if key == self._selected:
            return None
        if self.pad not in self._tracks:
            allowed = ", ".join(self._tracks) if self.n_ports > 1 else "soft, medium, stiff"
            return f"unknown pad {self.pad!r}; allowed: {allowed}"
        F, f_filter = self.static_load, self.load_filter_frequency
        if not math.isfinite(F):
            return f"static_load must be finite, got {F!r}"
        sched = None
        if not (math.isfinite(f_filter) and 0.0 <= f_filter <= FILTER_MAX):
            return (f"load_filter_frequency = {f_filter!r} Hz is outside the allowed "
                    f"range 0 to {FILTER_MAX:g} Hz")
        if self.n_ports > 1 and self.pad in self._grids:  # any common load of the grid
            grid = self._grids[self.pad]
            if not grid.load_min <= F <= grid.load_max:
                return (f"static_load = {F!r} N is outside the range this multi-port FMU "
                        f"serves: allowed {grid.load_min:.6g} to {grid.load_max:.6g} N "
                        f"(every wheel at it)")
            error = self._check_wheel_loads(grid)
            if error:
                return error
            track = grid.track_at(self.wheel_loads())
            limit = max(grid.static_deflection(grid.load_max, p) for p in range(self.n_ports))
            j = int(np.argmax(track.w0))
            if track.w0[j] > limit * (1 + 1e-12):  # the served range ends at this deflection
                return (f"static_load[{j + 1}] = {self.wheel_loads()[j]:.17g} N gives a static "
                        f"rail deflection of {track.w0[j] * 1e3:.6g} mm at wheel {j + 1}, "
                        f"beyond the largest this FMU serves ({limit * 1e3:.6g} mm, where "
                        f"the range ends: the pad's applicability limit)")
            if f_filter > 0:  # each wheel follows its own load
                sched = grid.scheduled(f_filter)
        elif self.n_ports > 1:
            track = self._tracks[self.pad]
            if f_filter > 0:
                return (f"load_filter_frequency = {f_filter!r} Hz: this multi-port FMU was "
                        "built without a load grid (its fixed load only); allowed: 0")
            for j, x in enumerate(self.wheel_loads()):
                if not math.isclose(x, track.static_load, rel_tol=1e-9):
                    name = "static_load" if self._loads[j] == 0.0 else f"static_load[{j + 1}]"
                    return (f"{name} = {x!r} N, but this multi-port FMU serves "
                            f"{track.static_load!r} N only (allowed range "
                            f"{track.static_load:.6g} to {track.static_load:.6g} N)")
        else:
            grid = self._grids[self.pad]
            if not grid.load_min <= F <= grid.load_max:
                return (f"static_load = {F!r} N is outside the range served with pad "
                        f"{self.pad!r}: allowed {grid.load_min:.6g} to {grid.load_max:.6g} N")
            track = grid.track(F)
            if f_filter > 0:
                sched = grid.scheduled(f_filter)
        self._selected = key
        self._active, self._cache, self._sched = track, {}, sched
        if sched is None:  # one port: the state, then the step's four input slots (do_step)
            self._x = np.zeros(track.order + (4 if self.n_ports == 1 else 0))
            self._xf = None
        else:  # at rest in equilibrium under static_load (each wheel's)
            self._x = np.zeros((len(grid.loads), sched.n))
            self._xf = (np.array([F, 0.0]) if self.n_ports == 1 else
                        np.array([[x, 0.0] for x in self.wheel_loads()]).reshape(-1))
        N = self.n_ports
        self._w0[:] = track.w0
        self.static_deflection = float(track.w0[0])
        self.fit_band_low, self.fit_band_high = track.band
        self.fit_order = track.order
        self.damping_law = track.damping
        self._out = track.w0.tolist() + [0.0] * N
        return None

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = float(start_time)

    def _log_error(self, text, status=Fmi2Status.error, category=_ERROR_CATEGORY):
        """Log at status error, reusing the text objects (pythonfmu keeps each one alive)."""
        if text not in self._messages:
            if len(self._messages) >= MESSAGES:
                text = "further refusals (reasons no longer logged in full)"
            self._messages.setdefault(text, text)
        self.log(self._messages[text], status, category)

    def _port_name(self, stem, j):
        return stem if self.n_ports == 1 else f"{stem}[{j + 1}]"

    def exit_initialization_mode(self):
        error = self._load_error or self._select()
        if not error:
            N = self.n_ports
            if not self._force_set:  # at rest in equilibrium under static_load
                self._uin[:N] = ([float(self.static_load)] if N == 1 else
                                 [float(x) for x in self.wheel_loads()])
            bad = [j for j in range(N) if not math.isfinite(self._uin[j])]
            if bad:
                error = (f"{self._port_name('contact_force', bad[0])} must be finite, got "
                         f"{self._uin[bad[0]]!r}")
            elif self._sched is not None:  # the outputs at rest under the force the host set
                self._out = self._sched.outputs(self._xf, self._x,
                                                self._uin[0] if N == 1 else self._uin[:N])
            else:  # w0 and the force's direct feed-through to the velocity, as in each step
                track = self._active
                dF = np.asarray(self._uin[:N], dtype=float) - track.static_load
                self._out = track.w0.tolist() + track.CB.dot(dF).tolist()
        if not error and len(set(self.wheel_loads())) > 1 and self.n_ports > 1:
            self._log_error(  # what the dynamics are (docs/loads-and-wheels.md)
                "per-wheel loads: the dynamic model is the common-load one at their mean "
                f"{float(np.mean(self.wheel_loads())):.6g} N (its error against the receptance "
                "matrix under the unequal loads grows with their spread, most near the zone "
                "transitions: see the documentation); the static deflections are per wheel",
                Fmi2Status.warning,
                _WARNING_CATEGORY)
        if error:
            self.log(error, Fmi2Status.error, _ERROR_CATEGORY)
            # PythonFMU reports a raised exception as fmi2Fatal: the only non-OK status here
            _keep_alive(self, type(self), self.log_queue)
            raise ValueError(error)
        self._initialised = True

    def terminate(self):
        self._terminated, self._ready = True, False

    # --- stepping --------------------------------------------------------------------------

    def _refuse(self, reason):
        self._log_error(reason)
        return False

    def _bad_input(self):
        """Reason text for the first non-finite input, or None."""
        N = self.n_ports
        for k, value in enumerate(self._uin):
            if not math.isfinite(value):
                stem = ("contact_force", "contact_force_rate", "contact_force_rate2",
                        "contact_force_rate3")[k // N]
                return f"{self._port_name(stem, k % N)} must be finite, got {value!r}"
        return None

    def _not_ready(self):
        """Why no step can run now, or None (and :attr:`_ready` set until the next
        terminate or FMU-state restore: the fixed parameters cannot change in between)."""
        if self._terminated:  # as the native FMUs: a discard
            return "doStep refused: the FMU is terminated (fmi2Terminate was called)"
        if not self._initialised:
            return ("doStep refused: the FMU is not initialised (exitInitializationMode "
                    "failed or was not called)")
        if self._load_error:
            return self._load_error
        if self._selected != self._key():
            error = self._select()
            if error:
                return error
        self._ready = True
        return None

    def do_step(self, current_time, step_size):
        if not self._ready:
            reason = self._not_ready()
            if reason:
                return self._refuse(reason)
        h = float(step_size)
        if not 0.0 < h < math.inf:  # NaN too
            return self._refuse(f"step size must be finite and > 0 s, got {step_size!r}")
        t = self._time
        if not abs(current_time - t) <= 1e-9 * max(1.0, abs(t)):
            return self._refuse(
                f"step from t = {current_time!r} s would go backwards (communication time "
                f"is {t!r} s)" if current_time < t else
                f"step starts at t = {current_time!r} s, but the previous one ended at "
                f"{t!r} s")
        u = self._uin
        if not math.isfinite(sum(u)):
            reason = self._bad_input()
            if reason:
                return self._refuse(reason)
        if self._sched is not None:
            return self._scheduled_step(current_time, h)
        track = self._active
        N = self.n_ports
        pair = self._cache.get(h)
        if pair is None:
            if len(self._cache) >= CACHE_SIZE:
                self._cache.clear()
            pair = self._cache[h] = self._step_map(track, h)
        F0 = track.static_load
        held = not any(u[N:])  # a held force uses Γ's first columns only: the rate
        # columns of a very long step are infinite (h^4), and inf * 0 would be NaN
        if N == 1:  # one matrix-vector product: the common case, most of its cost is numpy's
            dF = u[0] - F0
            z = self._x
            z[-4:] = dF, u[1], u[2], u[3]
            x = pair[:, :-3].dot(z[:-3]) if held else pair.dot(z)
            y, yd = x[-4:-2].tolist()
            dF_end = dF + h * (u[1] + h * (u[2] / 2 + h * u[3] / 6))  # the cubic at t0 + h
            out = [track.w00 + y, yd + track.cb * dF_end]
        else:
            U = np.reshape(u, (4, N))
            U[0] -= F0
            x = pair[0].dot(self._x)
            x += pair[1][:, :N].dot(U[0]) if held else pair[1].dot(U.reshape(-1))
            y = track.outputs.dot(x)
            dF_end = U[0] + h * (U[1] + h * (U[2] / 2 + h * U[3] / 6))
            out = (track.w0 + y[:N]).tolist() + (y[N:] + track.CB.dot(dF_end)).tolist()
        if not math.isfinite(sum(out)):  # state kept
            return self._refuse(f"over a step of {h!r} s the force's Taylor cubic "
                                "(contact_force_rate, _rate2, _rate3) gives a non-finite "
                                "state; take shorter steps or hold the force")
        self._x, self._out = x, out
        self._time = current_time + h
        return True

    def _step_map(self, track, h):
        """The exact map of a step ``h`` (s): ``(Φ, Γ)`` of the cubic hold
        (:meth:`_Track.hold`); one port: the one matrix ``M`` (n + 4, n + 4) with
        ``M z = (x⁺, C x⁺, C A x⁺, 0, 0)`` for ``z = (x, ΔF, Ḟ, F̈, F⃛)``, so that a step
        is one product and the state vector keeps the four input slots after the state."""
        Phi, Gam = track.hold(h)
        if self.n_ports > 1:
            return Phi, Gam
        n = Phi.shape[0]
        PG = np.hstack([Phi, Gam])
        M = np.zeros((n + 4, n + 4))
        M[:n] = PG
        M[n:n + 2] = track.outputs @ PG
        return M

    def _scheduled_step(self, current_time, h):
        sched, u = self._sched, self._uin
        with np.errstate(over="ignore", invalid="ignore"):  # expm of a very long step
            Pff, Gf, Pxf, Pxx, Gx = sched.hold(h)
            xf = self._xf
            X = (Pxx @ self._x[:, :, None])[..., 0]
            X += Pxf @ xf
            X += Gx @ u
            xf = Pff @ xf + Gf @ u
            N = sched.N
            if N == 1:
                F_end = u[0] + h * (u[1] + h * (u[2] / 2 + h * u[3] / 6))
            else:
                U = np.reshape(u, (4, N))
                F_end = U[0] + h * (U[1] + h * (U[2] / 2 + h * U[3] / 6))
            out = sched.outputs(xf, X, F_end) if np.isfinite(xf).all() else [math.nan]
        if not math.isfinite(sum(out)):  # the matrix exponential overflowed: a step that long
            if any(u[N:]):  # state kept
                return self._refuse(f"over a step of {h!r} s the force's Taylor cubic "
                                    "(contact_force_rate, _rate2, _rate3) gives a non-finite "
                                    "state; take shorter steps or hold the force")
            # a held force: the filter has reached it and the grid models are at rest
            xf = np.array([[x, 0.0] for x in u[:N]]).reshape(-1)
            X = np.zeros_like(self._x)
            out = sched.outputs(xf, X, u[0] if N == 1 else u[:N])
        self._x, self._xf = X, xf
        grid = sched.grid
        Fb = xf[0::2]
        if (not (grid.load_min <= Fb.min() and Fb.max() <= grid.load_max)
                and "range" not in self._warned):
            self._warned.add("range")
            bad = Fb[np.argmax(np.abs(Fb - np.clip(Fb, grid.load_min, grid.load_max)))]
            self._log_error(f"the filtered load {bad:.6g} N at t = {current_time + h:.6g} s "
                            f"left the served range {grid.load_min:.6g} to "
                            f"{grid.load_max:.6g} N: the model is held at the range end "
                            "(warned once)", Fmi2Status.warning, _WARNING_CATEGORY)
        self._out = out
        self._time = current_time + h
        return True

    # --- per-step exchange: the host sets the force and reads the outputs every step --------

    def _settable(self, vrs, kinds):
        """The value references that may be set now; the others are refused and logged."""
        ok = []
        for vr in vrs:
            var = self.vars.get(vr)
            if var is None or not isinstance(var, kinds):
                self._log_error(f"value reference {vr} is not a settable "
                                f"{kinds.__name__} of this FMU")
            elif var.causality not in (_IN, _PAR):
                self._log_error(f"{var.name} is {var.causality.name}: it cannot be set")
            elif self._initialised and var.variability == _FIXED:
                self._log_error(f"{var.name} is a fixed parameter: it cannot be set after "
                                f"initialisation (kept {var.getter()!r})")
            else:
                ok.append(vr)
        return ok

    def set_real(self, vrs, values):
        if vrs == self._vr_cubic:  # fast paths of the co-simulation loop
            self._uin = list(values)
        elif vrs == self._vr_force:
            self._uin[:self.n_ports] = values
        else:
            self._set_checked(vrs, values, Real)
            return
        if not self._initialised:
            self._force_set = True

    def set_string(self, vrs, values):
        self._set_checked(vrs, values, String)

    def set_integer(self, vrs, values):
        self._set_checked(vrs, values, Integer)

    def set_boolean(self, vrs, values):
        self._set_checked(vrs, values, Boolean)

    def _set_checked(self, vrs, values, kind):
        keep = set(self._settable(vrs, kind))
        for vr, value in zip(vrs, values):
            if vr in keep:
                self.vars[vr].setter(value)
        self._preview()

    def _preview(self):
        """Before exit-initialisation: the calculated values and outputs (at rest) of the
        parameters set so far, as a host may read them in initialisation mode; a value that
        is not served leaves the last accepted ones (exit-initialisation reports it)."""
        if not self._initialised and not self._load_error:
            self._select()

    def get_real(self, vrs):
        if vrs == self._vr_out:
            return self._out
        return self._get(vrs, Real, float, math.nan)

    def _get(self, vrs, kind, convert, missing):
        """Values of ``vrs`` of type ``kind``; any other reference is refused, logged and
        read as ``missing`` (an exception here would be fmi2Fatal, PythonFMU's only other
        status)."""
        out = []
        for vr in vrs:
            var = self.vars.get(vr)
            if isinstance(var, kind):
                out.append(convert(var.getter()))
            else:
                self._log_error(f"unknown {kind.__name__} value reference {vr} (read as "
                                f"{missing!r})")
                out.append(missing)
        return out

    def get_integer(self, vrs):
        return self._get(vrs, Integer, int, 0)

    def get_boolean(self, vrs):
        return self._get(vrs, Boolean, bool, False)

    def get_string(self, vrs):
        return self._get(vrs, String, str, "")

    # --- FMU state: the state vector is not a registered variable ---------------------------

    # the state is a tuple of the values themselves, not copies: the state vector, the
    # outputs and the filter state are replaced by every step, never changed in place (the
    # one-port step writes only the input slots after the state); the inputs are copied
    _STATE_KEYS = ("pad", "static_load", "filter", "time", "u", "x", "out", "xf", "phase",
                   "loads")

    def _get_fmu_state(self):
        return (self.pad, self.static_load, self.load_filter_frequency, self._time,
                list(self._uin), self._x, self._out, self._xf,
                (self._initialised, self._terminated), list(self._loads))

    def _set_fmu_state(self, state):
        self.pad, self.static_load, self.load_filter_frequency = state[:3]
        self._loads = list(state[9])
        self._select()
        self._time, uin, self._x, self._out, self._xf, phase = state[3:9]
        self._uin = list(uin)
        self._initialised, self._terminated = phase
        self._ready = False

    @staticmethod
    def _fmu_state_to_bytes(state):
        doc = dict(zip(RailTrack._STATE_KEYS, state))
        doc["x"] = doc["x"].tolist()
        doc["xf"] = None if doc["xf"] is None else doc["xf"].tolist()
        return json.dumps(doc).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data):
        doc = json.loads(data.decode("utf-8"))
        doc["x"] = np.array(doc["x"], dtype=float)
        doc["xf"] = None if doc["xf"] is None else np.array(doc["xf"], dtype=float)
        doc["phase"] = tuple(doc["phase"])
        return tuple(doc[k] for k in RailTrack._STATE_KEYS)
