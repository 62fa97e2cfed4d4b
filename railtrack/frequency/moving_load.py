"""The rail under a constant load moving over preloaded discrete supports (docs/model.md 12).

The bay-scheduled model (12.2) takes the static load's deflection under the moving wheel as
quasi-static, ``w0(ξ)``. This module computes what the load's motion adds, ``δ(ξ; V)``, so
that the rail under a constant force ``Q`` moving at ``V`` is ``w0(ξ) + δ(ξ; V)``.

Method (a harmonic balance of the linearised, space–time periodic track):

- ``W(x; s)``, the nonlinear statics (11.7) under the load at ``s``, gives the rail's
  deflection ``w`` and rotation ``ψ`` at ``n_nodes`` points per bay, the sleeper's ``z``,
  the layer force ``R`` and each layer's tangent, as functions of the distance
  ``r = x − s`` from the load. Periodicity makes one function of ``r`` per point of the
  bay; they are sampled at ``n_xi`` load positions per bay.
- With ``s = V t`` and ``w = W + u``, the layers ``R = f(∂t) B(·)`` (the damping law
  ``f`` acting on the static law's force: ``1 + τ ∂t`` for the viscous law) linearised
  about ``W`` give for ``u``:

      M ü + K_rail u + f(∂t)[k_t(t) u_layer] = −M Ẅ − (f(∂t) − 1) R(W)       (12.4)

  (M: rail mass and rotary inertia, sleeper masses). The tangents ``k_t(t) = k(x_k − V t)``
  travel with the load: the system is linear, time-varying, and periodic in space–time,
  ``u(x + d, t + T) = u(x, t)``, ``T = d/V``.
- On a ring of ``n_bays`` bays (the load comes round every ``n_bays T``) the frequencies
  are ``ω_n = n Ω/n_bays``, ``Ω = 2π/T``, |n| ≤ ``n_bays n_harm``, and a field at
  ``ω_n`` takes the Bloch phase ``e^{−iω_n T}`` from one bay to the next. Each frequency's
  bay (``n_nodes`` exact Timoshenko/Euler–Bernoulli span elements (11.3), the sleeper, the
  unloaded tangents) is condensed onto the support's rail and sleeper displacements; the
  tangents' excess over the unloaded ones couples the frequencies by convolution with its
  spectrum. One dense solve gives every frequency.
- The rail under the load at ``ξ`` is ``Σ_n U_n(ξ d) e^{iω_n ξ T}``.

Leaving out ``k_t``'s motion (the track frozen under the wheel) misses most of the 2V/d
line at 160 km/h; putting the damping law outside ``k_t`` (``f(∂t)[k_t u]``, not
``k_t f(∂t) u``) is what the layers' ``R = B(u) + τ ∂t B(u)`` require: the damper force
jumps where a support crosses its transition, and the crossing moves with ``u``.
"""
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, integer, number, require
from ..track.discrete_equilibrium import discrete_equilibrium
from ..track.timoshenko import RailBeam, span_stiffness

__all__ = ["MovingStaticLoad", "moving_static_load", "LAWS"]

LAWS = ("causal", "viscous")
"""Damping laws with a time-domain meaning (the fits' laws)."""


@dataclass(frozen=True)
class MovingStaticLoad:
    """``δ(ξ; V)``: the rail under a constant moving load minus the quasi-static ``w0(ξ)``."""

    speeds: np.ndarray
    """Speeds V, m/s, shape (n_v,)."""
    xi: np.ndarray
    """Bay positions ``k/n_nodes``, shape (n_nodes,)."""
    correction: np.ndarray
    """``δ(ξ_k; V_j)``, m, shape (n_v, n_nodes); positive downward."""
    w0: np.ndarray
    """The quasi-static ``w0(ξ_k)``, m, shape (n_nodes,)."""
    load: float
    """The load Q, N."""
    damping: str
    """Layer damping law."""

    def harmonics(self, orders):
        """Peak-amplitude phasors of ``δ`` at the bay harmonics ``orders`` (k V/d, k ≥ 1;
        ``2 ⟨δ e^{−2πikξ}⟩``; k = 0: the mean), complex, shape (n_v, len(orders))."""
        k = np.asarray(orders)
        E = np.exp(-2j * np.pi * np.outer(self.xi, k))
        return (self.correction @ E) / self.xi.size * np.where(k == 0, 1, 2)


def _signed(factor, omega):
    """A layer factor at signed frequencies: Hermitian, ``f(−ω) = conj f(ω)``."""
    f = factor(np.abs(omega))
    return np.where(omega < 0, np.conj(f), f)


def _histories(params, pad, load, beam, law, n_xi, n_nodes, reach):
    """Static fields against the distance from the load, on one sorted r grid.

    Returns ``r`` (m, sorted), the rail's ``w`` and ``ψ`` at each of the ``n_nodes``
    points of a bay, shape (n_nodes, n_r), and the support's ``z``, ``R``, ``k_pad``,
    ``k_ballast`` (n_r,), the unloaded tangents and ``w0(ξ)`` at ``n_xi`` positions.
    """
    d = params.d
    xis = np.arange(n_xi) / n_xi
    m = np.arange(-reach, reach + 1)
    offs = np.arange(n_nodes) * d / n_nodes
    w, psi, z, R, kp, kb, w0 = [], [], [], [], [], [], []
    for xi in xis:
        eq = discrete_equilibrium(params, pad, load, xi, beam, law)
        u = np.stack([eq.solution.dofs(float(x))[0, :, 0].real
                      for x in (m[:, None] * d + offs[None, :]).ravel()])
        w.append(u[:, 0].reshape(m.size, n_nodes))
        psi.append(u[:, 1].reshape(m.size, n_nodes))
        sup = {int(round(s.x / d)): s for s in eq.supports}
        ku = eq.unloaded
        k_series = ku[0] * ku[1] / (ku[0] + ku[1])
        rows = []
        for i, k in enumerate(m):
            s = sup.get(int(k))
            w_sup = w[-1][i, 0]
            rows.append((w_sup - s.pad_deflection, s.pad_force, s.pad_stiffness,
                         s.ballast_stiffness) if s is not None else
                        (w_sup * k_series / ku[1], w_sup * k_series, ku[0], ku[1]))
        rows = np.array(rows).T
        for lst, v in zip((z, R, kp, kb), rows):
            lst.append(v)
        w0.append(eq.w0[0])
    r = (m[None, :] - xis[:, None]) * d  # (n_xi, n_m): support k relative to the load
    order = np.argsort(r.ravel())

    def grid(a):
        return np.asarray(a).ravel()[order]
    W = np.stack([grid(np.array(w)[:, :, j]) for j in range(n_nodes)])
    PS = np.stack([grid(np.array(psi)[:, :, j]) for j in range(n_nodes)])
    return (r.ravel()[order], W, PS, grid(z), grid(R), grid(kp), grid(kb), eq.unloaded,
            np.array(w0))


def _second_difference(v, h):
    out = np.zeros_like(v)
    out[1:-1] = (v[2:] - 2 * v[1:-1] + v[:-2]) / h**2
    return out


def _cells(rail, d, n_nodes, omega, k_unloaded, ms, fp, fb, speed):
    """Bloch-reduced bay at each ``omega`` (rad/s, any sign), unloaded tangents: DOFs
    ``[w_0, ψ_0, …, w_{P−1}, ψ_{P−1}, z]``, shape (n, 2P+1, 2P+1)."""
    P, n = n_nodes, omega.size
    Ke = span_stiffness(rail, d / P, np.abs(omega))
    Ke = np.where((omega < 0)[:, None, None], np.conj(Ke), Ke)
    full = np.zeros((n, 2 * P + 2, 2 * P + 2), dtype=complex)
    for j in range(P):
        full[:, 2 * j:2 * j + 4, 2 * j:2 * j + 4] += Ke
    lam = np.exp(-1j * omega * d / speed)  # node P is node 0 of the next bay
    T = np.zeros((n, 2 * P + 2, 2 * P), dtype=complex)
    T[:, np.arange(2 * P), np.arange(2 * P)] = 1
    T[:, 2 * P, 0] = lam
    T[:, 2 * P + 1, 1] = lam
    D = np.zeros((n, 2 * P + 1, 2 * P + 1), dtype=complex)
    D[:, :2 * P, :2 * P] = np.conj(np.swapaxes(T, 1, 2)) @ full @ T
    kpf, kbf = k_unloaded[0] * fp, k_unloaded[1] * fb
    D[:, 0, 0] += kpf
    D[:, 0, -1] -= kpf
    D[:, -1, 0] -= kpf
    D[:, -1, -1] += kpf + kbf - ms * omega**2
    return D


def moving_static_load(params, pad, speeds, beam="timoshenko", damping="causal", load=None,
                       law="bilinear", n_xi=48, n_nodes=24, n_bays=24, n_harm=16):
    """``δ(ξ; V)`` of a constant load moving on the preloaded discrete track (12.4).

    Parameters
    ----------
    params : TrackParameters
    pad : str or pad variant
    speeds : array_like, shape (n_v,)
        Speeds, m/s, > 0.
    beam : {"timoshenko", "euler-bernoulli"}
    damping : {"causal", "viscous"}
        Layer law (the fits' time-domain law).
    load : float, optional
        The load Q, N (default: the parameter set's).
    law : {"bilinear", "curve"}
        Support law of the statics.
    n_xi : int
        Load positions per bay of the statics (the tangents' switches are placed to
        ``d/n_xi``).
    n_nodes : int
        Rail points per bay: the output's ξ grid and the lumping of the rail's inertia.
    n_bays : int
        Bays of the ring (the static bowl and the track's memory must fit in it).
    n_harm : int
        Highest bay harmonic ``k V/d`` of the frequencies kept.

    Returns
    -------
    MovingStaticLoad

    Examples
    --------
    >>> from railtrack.track.parameters import load_parameters
    >>> m = moving_static_load(load_parameters(), "medium", [160 / 3.6])  # doctest: +SKIP
    >>> abs(m.harmonics([2])[0, 0])  # doctest: +SKIP
    """
    require(damping in LAWS, f"damping must be one of {', '.join(LAWS)} for the moving "
            f"static load, got {damping!r}")
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    require(speeds.ndim == 1 and speeds.size > 0 and np.all(np.isfinite(speeds))
            and np.all(speeds > 0), "speeds must be finite and > 0 m/s")
    n_xi = integer("n_xi", n_xi, 8, 4096)
    n_nodes = integer("n_nodes", n_nodes, 4, 256)
    n_bays = integer("n_bays", n_bays, 8, 256)
    n_harm = integer("n_harm", n_harm, 2, 256)
    load = params.load if load is None else number("load", load, "N")
    if n_xi % n_nodes:
        raise ParameterError(f"n_xi must be a multiple of n_nodes ({n_nodes}), got {n_xi}")
    if 2 * n_harm >= n_xi:  # the histories' spectra alias beyond the n_xi/2-th harmonic
        raise ParameterError(f"n_harm must be < n_xi/2 = {n_xi // 2} (the statics sample "
                             f"{n_xi} positions per bay), got {n_harm}")
    d = params.d
    # lossless, as the statics: the rail's hysteretic loss on the moving field would need
    # its own forcing term, −(K_rail(ω) − K_rail(0)) W (docs/model.md 12)
    rail = RailBeam.of(params, beam, eta=0.0)
    ms = params.sleeper_mass / 2  # the rail's rotary inertia is the beam's (0: Euler–Bernoulli)
    pd, bd = params.layer_damping(pad)
    r, W, PS, Z, R, KP, KB, ku, w0 = _histories(params, pad, load, beam, law, n_xi,
                                                n_nodes, n_bays // 2)
    h = d / n_xi
    # the ring's wrap: fields fade out over the last 3 bays
    taper = np.sin(0.5 * np.pi * np.clip((n_bays // 2 * d - np.abs(r)) / (3 * d), 0, 1))**2
    # inertia forces of the quasi-static field per V²: −m ∂²W/∂t² = −m V² ∂²W/∂r²
    accel = -params.m * d / n_nodes * np.stack([_second_difference(v, h) for v in W])
    accel_rot = -rail.rho_I * d / n_nodes * np.stack([_second_difference(v, h) for v in PS])
    accel_z = -ms * _second_difference(Z, h)
    P = n_nodes
    c = np.array([0, 2 * P])
    rest = np.setdiff1d(np.arange(2 * P + 1), c)
    out = np.empty((speeds.size, P))
    for iv, V in enumerate(speeds):
        N = n_bays * n_harm
        n = np.arange(-N, N + 1)
        om = n * (2 * np.pi * V / d) / n_bays

        fp, fb = _signed(lambda w: pd.factor(damping, w), om), \
            _signed(lambda w: bd.factor(damping, w), om)
        # (1/T_ring) ∫ f(x_0 − V t) e^{−iωt} dt = (1/(n_bays d)) ∫ f(r) e^{iωr/V} dr for every
        # history f(r) at once (node j's phase e^{−iω x_j/V} and its offset in r cancel)
        hist = taper[:, None] * np.column_stack([V**2 * accel.T, V**2 * accel_rot.T,
                                                 V**2 * accel_z, R])
        spec = np.exp(1j * np.outer(om, r) / V) @ hist * (h / (n_bays * d))
        F = np.zeros((n.size, 2 * P + 1), dtype=complex)
        F[:, 0:2 * P:2], F[:, 1:2 * P:2] = spec[:, :P], spec[:, P:2 * P]
        Rh = spec[:, -1]
        F[:, 0] -= (fp - 1) * Rh
        F[:, 2 * P] = spec[:, -2] + (fp - fb) * Rh
        D = _cells(rail, d, P, om, ku, ms, fp, fb, V)
        X = np.linalg.solve(D[:, rest][:, :, rest],
                            np.concatenate([D[:, rest][:, :, c], F[:, rest, None]], axis=2))
        S = D[:, c][:, :, c] - D[:, c][:, :, rest] @ X[:, :, :2]
        G = F[:, c] - (D[:, c][:, :, rest] @ X[:, :, 2:])[:, :, 0]
        dn = np.arange(-2 * N, 2 * N + 1) * (2 * np.pi * V / d) / n_bays
        idx = n[:, None] - n[None, :] + 2 * N
        dk = np.exp(1j * np.outer(dn, r) / V) @ (taper[:, None] * np.column_stack(
            [KP - ku[0], KB - ku[1]])) * (h / (n_bays * d))
        Cp = dk[idx, 0] * fp[:, None]  # f(∂t)[Δk(t) u]: the law at the row's ω_n
        Cb = dk[idx, 1] * fb[:, None]
        A = np.zeros((2 * n.size, 2 * n.size), dtype=complex)
        for a in (0, 1):
            for b in (0, 1):
                A[a::2, b::2] = np.diag(S[:, a, b])
        A[0::2, 0::2] += Cp
        A[0::2, 1::2] -= Cp
        A[1::2, 0::2] -= Cp
        A[1::2, 1::2] += Cp + Cb
        Xc = np.linalg.solve(A, G.reshape(-1)).reshape(n.size, 2)
        U = np.zeros((n.size, 2 * P + 1), dtype=complex)
        U[:, c] = Xc
        U[:, rest] = X[:, :, 2] - (X[:, :, :2] @ Xc[:, :, None])[:, :, 0]
        xk = np.arange(P) / P
        out[iv] = np.real(np.sum(U[:, 0:2 * P:2] * np.exp(1j * np.outer(om, xk * d / V)),
                                 axis=0))
    return MovingStaticLoad(speeds, np.arange(P) / P, out, w0[::n_xi // P], float(load),
                            damping)
