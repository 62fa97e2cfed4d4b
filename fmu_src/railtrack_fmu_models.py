"""The track models of RailTrack.fmu's slave (``railtrack_fmu.py``, which loads this file
from beside itself): one model per pad and load, the load grids and the load-scheduled
model, parsed from the fit resources and shared by the instances.

Any static load (one wheel): the host sets ``static_load`` before initialisation anywhere
in the served range (the load fits' ``load_min`` to the pad's ``load_max``; the model
description's min/max are the range every pad serves). The dynamic model at load ``F`` is
the positive blend ``(1 - λ) α_j + λ α_{j+1}`` of the two neighbouring grid fits
(``railtrack_load_fits/<pad>.json``), a parallel connection; ``λ`` is linear in
``sqrt(F - o_j)`` (``o_j`` the document's ``origins``); ``static_deflection`` is the cubic
Hermite interpolant of the grid's ``w0`` with the exact slopes. At a grid load (the
parameter set's load among them) only one model has weight: there the FMU is the fixed-load
fit. ``load_filter_frequency`` > 0 (Hz): load-scheduled run (MODEL.md 8): a critically
damped filter ``F̄`` of the force at that corner, every grid model driven by ``F − F̄``,
output ``w0(F̄) + Σ λ_i(F̄) y_i``; a filtered load beyond the served range clamps the weights
to the end model. Multi-port FMUs (N >= 2 wheels) built with the bogie's load grid
(``railtrack_load_fits/bogie.json``) serve any common static load of its range the same way
(every wheel at ``static_load``; per-wheel ``static_deflection[j]`` from the grid's
per-wheel curves), and per-wheel loads ``static_load[j]`` within ±25 % of their mean
(:meth:`_LoadGrid.track_at`: the dynamics of the common load at the mean, per-wheel static
deflections); without it, the parameter set's load only (:func:`select_model`).

Over a step the force is the Taylor cubic about the step start
``F(t0 + τ) = F + Ḟ τ + F̈ τ²/2 + F⃛ τ³/6``; the response to it is exact for the model
(closed form per eigenvalue, :meth:`_Track.hold`; the scheduled run: augmented matrix
exponential, :meth:`_Scheduled.hold`).

Needs numpy only (the scheduled run also scipy); never imports railtrack.
"""
import hashlib
import json
import math
from bisect import bisect_right
from pathlib import Path

import numpy as np

PADS = ("soft", "medium", "stiff")
FIT_FOLDER = "railtrack_fits"
LOAD_FIT_FOLDER = "railtrack_load_fits"  # one compact load-grid document per pad
BOGIE_FIT = "bogie.json"  # a multi-port FMU carries this one fit (its pad only)
CACHE_SIZE = 32  # step sizes whose (Φ, Γ) are kept
DECAYED = -700.0  # Re(λh) below which e^{λh} (< 1e-304) is 0 to double precision
BLEND_CACHE = 8  # blended models kept (one per static load in use)
FILTER_MAX = 20.0  # Hz: load_filter_frequency's max (well below the 44 Hz resonance)
SHARED_MAX = 32  # fit resources kept parsed per process (shared by the instances)
SPREAD_MAX = 0.25  # per-wheel static loads: each within ±25 % of their mean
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

    def step_map(self, h):
        """The exact map of a step ``h`` (s): ``(Φ, Γ)`` of the cubic hold
        (:meth:`hold`); one port: the one matrix ``M`` (n + 4, n + 4) with
        ``M z = (x⁺, C x⁺, C A x⁺, 0, 0)`` for ``z = (x, ΔF, Ḟ, F̈, F⃛)``, so that a step
        is one product and the state vector keeps the four input slots after the state."""
        Phi, Gam = self.hold(h)
        if self.N > 1:
            return Phi, Gam
        n = Phi.shape[0]
        PG = np.hstack([Phi, Gam])
        M = np.zeros((n + 4, n + 4))
        M[:n] = PG
        M[n:n + 2] = self.outputs @ PG
        return M

    def step(self, pair, x, u, h):
        """One step ``h`` (s) of the map ``pair`` (:meth:`step_map` of ``h``) from the state
        ``x`` under the force polynomial ``u`` (N, total forces ``F_1..F_N``, then the
        rates ``Ḟ``, ``F̈``, ``F⃛`` of every port): ``(x⁺, outputs)``, the outputs
        ``[w_1..w_N, w'_1..w'_N]`` at the step end; None when they are not finite (a step
        too long for the cubic). One port: ``x`` has the four input slots after the state,
        written here."""
        N = self.N
        F0 = self.static_load
        held = not any(u[N:])  # a held force uses Γ's first columns only: the rate
        # columns of a very long step are infinite (h^4), and inf * 0 would be NaN
        if N == 1:  # one matrix-vector product: the common case, most of its cost is numpy's
            dF = u[0] - F0
            x[-4:] = dF, u[1], u[2], u[3]
            x = pair[:, :-3].dot(x[:-3]) if held else pair.dot(x)
            y, yd = x[-4:-2].tolist()
            dF_end = dF + h * (u[1] + h * (u[2] / 2 + h * u[3] / 6))  # the cubic at t0 + h
            out = [self.w00 + y, yd + self.cb * dF_end]
        else:
            U = np.reshape(u, (4, N))
            U[0] -= F0
            x = pair[0].dot(x)
            x += pair[1][:, :N].dot(U[0]) if held else pair[1].dot(U.reshape(-1))
            y = self.outputs.dot(x)
            dF_end = U[0] + h * (U[1] + h * (U[2] / 2 + h * U[3] / 6))
            out = (self.w0 + y[:N]).tolist() + (y[N:] + self.CB.dot(dF_end)).tolist()
        return (x, out) if math.isfinite(sum(out)) else None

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

    def step(self, X, xf, u, h):
        """One step ``h`` (s) from the grid models' states ``X`` (g, n) and the filter state
        ``xf`` under the force polynomial ``u`` (4N, as :meth:`_Track.step`): ``(X⁺, xf⁺,
        outputs)`` (:meth:`outputs` at the step end), or None when a step that long
        overflows the matrix exponential under a force that is not held (a held force: the
        filter has reached it and the grid models are at rest)."""
        with np.errstate(over="ignore", invalid="ignore"):  # expm of a very long step
            Pff, Gf, Pxf, Pxx, Gx = self.hold(h)
            X0 = X
            X = (Pxx @ X0[:, :, None])[..., 0]
            X += Pxf @ xf
            X += Gx @ u
            xf = Pff @ xf + Gf @ u
            N = self.N
            if N == 1:
                F_end = u[0] + h * (u[1] + h * (u[2] / 2 + h * u[3] / 6))
            else:
                U = np.reshape(u, (4, N))
                F_end = U[0] + h * (U[1] + h * (U[2] / 2 + h * U[3] / 6))
            out = self.outputs(xf, X, F_end) if np.isfinite(xf).all() else [math.nan]
        if not math.isfinite(sum(out)):  # the matrix exponential overflowed: a step that long
            if any(u[N:]):
                return None
            xf = np.array([[x, 0.0] for x in u[:N]]).reshape(-1)
            X = np.zeros_like(X0)
            out = self.outputs(xf, X, u[0] if N == 1 else u[:N])
        return X, xf, out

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


def load_models(folder):
    """The models of the fit resources in ``folder`` (an FMU's resources):
    ``(tracks, grids, error)``, ``{pad: _Track}`` and ``{pad: _LoadGrid}``, or two empty
    dicts and the reason text when a resource is missing or corrupt (never raises: at
    instantiation an exception would be fatal)."""
    tracks, grids = {}, {}
    # a multi-port FMU carries one MIMO fit (bogie.json, N >= 2 ports, one pad)
    bogie = (folder / FIT_FOLDER / BOGIE_FIT).exists()
    # and, built from a stored bogie load grid, that grid (any common static load)
    names = ([f"{FIT_FOLDER}/{BOGIE_FIT}"]
             + ([f"{LOAD_FIT_FOLDER}/{BOGIE_FIT}"]
                if (folder / LOAD_FIT_FOLDER / BOGIE_FIT).exists() else []) if bogie else
             [f"{FIT_FOLDER}/{p}.json" for p in PADS]
             + [f"{LOAD_FIT_FOLDER}/{p}.json" for p in PADS])
    for name in names:
        try:
            pad = Path(name).stem
            if name.startswith(LOAD_FIT_FOLDER):
                grid = _shared_model(folder / name, _LoadGrid)
                grids[grid.pad if bogie else pad] = grid
            else:
                track = _shared_model(folder / name, _Track)
                tracks[track.pad or pad if bogie else pad] = track
        except Exception as exc:
            return {}, {}, (f"fit resource {name} is missing or corrupt "
                            f"({type(exc).__name__}: {exc}); rebuild the FMU")
    return tracks, grids, None


class Unserved(ValueError):
    """A pad, static load, per-wheel load or load filter frequency the models do not
    serve; the text says which value and the allowed range."""


def wheel_loads(loads, F):
    """The static load of every wheel (N): ``loads[j]`` (``static_load[j]``), or ``F``
    (the common ``static_load``) where it is 0."""
    return [x if x != 0.0 else F for x in loads]


def _check_wheel_loads(grid, L):
    """Why the per-wheel loads ``L`` (N) are not served by ``grid``, or None."""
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


def select_model(tracks, grids, n_ports, pad, F, f_filter, loads):
    """The model that serves ``pad`` at the static load ``F`` (N) with the load filter at
    ``f_filter`` (Hz) and, N >= 2, the per-wheel loads ``loads`` (N, 0 = ``F``):
    ``(track, sched, grid)``, the :class:`_Track`, the :class:`_Scheduled` model of a
    load-scheduled run (else None) and the :class:`_LoadGrid` they come from (None for a
    multi-port FMU without a load grid). ``tracks``, ``grids``: of :func:`load_models`.

    Raises :class:`Unserved` naming the value and the allowed range."""
    if pad not in tracks:
        allowed = ", ".join(tracks) if n_ports > 1 else "soft, medium, stiff"
        raise Unserved(f"unknown pad {pad!r}; allowed: {allowed}")
    if not math.isfinite(F):
        raise Unserved(f"static_load must be finite, got {F!r}")
    sched = grid = None
    if not (math.isfinite(f_filter) and 0.0 <= f_filter <= FILTER_MAX):
        raise Unserved(f"load_filter_frequency = {f_filter!r} Hz is outside the allowed "
                       f"range 0 to {FILTER_MAX:g} Hz")
    L = wheel_loads(loads, F)
    if n_ports > 1 and pad in grids:  # any common load of the grid
        grid = grids[pad]
        if not grid.load_min <= F <= grid.load_max:
            raise Unserved(f"static_load = {F!r} N is outside the range this multi-port FMU "
                           f"serves: allowed {grid.load_min:.6g} to {grid.load_max:.6g} N "
                           f"(every wheel at it)")
        error = _check_wheel_loads(grid, L)
        if error:
            raise Unserved(error)
        track = grid.track_at(L)
        limit = max(grid.static_deflection(grid.load_max, p) for p in range(n_ports))
        j = int(np.argmax(track.w0))
        if track.w0[j] > limit * (1 + 1e-12):  # the served range ends at this deflection
            raise Unserved(f"static_load[{j + 1}] = {L[j]:.17g} N gives a static "
                           f"rail deflection of {track.w0[j] * 1e3:.6g} mm at wheel {j + 1}, "
                           f"beyond the largest this FMU serves ({limit * 1e3:.6g} mm, where "
                           f"the range ends: the pad's applicability limit)")
        if f_filter > 0:  # each wheel follows its own load
            sched = grid.scheduled(f_filter)
    elif n_ports > 1:
        track = tracks[pad]
        if f_filter > 0:
            raise Unserved(f"load_filter_frequency = {f_filter!r} Hz: this multi-port FMU was "
                           "built without a load grid (its fixed load only); allowed: 0")
        for j, x in enumerate(L):
            if not math.isclose(x, track.static_load, rel_tol=1e-9):
                name = "static_load" if loads[j] == 0.0 else f"static_load[{j + 1}]"
                raise Unserved(f"{name} = {x!r} N, but this multi-port FMU serves "
                               f"{track.static_load!r} N only (allowed range "
                               f"{track.static_load:.6g} to {track.static_load:.6g} N)")
    else:
        grid = grids[pad]
        if not grid.load_min <= F <= grid.load_max:
            raise Unserved(f"static_load = {F!r} N is outside the range served with pad "
                           f"{pad!r}: allowed {grid.load_min:.6g} to {grid.load_max:.6g} N")
        track = grid.track(F)
        if f_filter > 0:
            sched = grid.scheduled(f_filter)
    return track, sched, grid
