"""Independent time-domain reference: a rigid wheel rolling on a long FE track on discrete
supports, through the nonlinear Hertz contact, integrated directly.

Used only by the tests; imports nothing of railtrack. Plain floats and arrays in; the FE
element is the cubic-Lagrange Timoshenko element of ``discrete_reference``.

Model (docs/model.md sections 5, 7, 11, 12; SI, positive downward)
-------------------------------------------------------------------
- Rail: ``element_matrices(..., "lagrange3")`` on a uniform mesh, ``elements_per_bay``
  (even) equal elements per bay, supports at ``x_k = k d``, k = −n_before … n_after, free
  ends half a bay beyond. Rail damping: Rayleigh ``a M_e + b K_e`` per element (``b`` alone
  is a loss factor ``η_r = ω b`` on E and G). Absorbing ends: over ``ramp_bays`` bays at
  each end a and b rise as t² to ``ramp_a``, ``ramp_b``.
- Support k: pad between the rail's w at x_k and the sleeper mass ``m_s``, ballast between
  sleeper and ground. Each layer ``R = B(u) + τ k_t(u) u̇``: ``B`` bilinear (k_e, k_r, u_0)
  (the elastic branch continues below 0; ``u_0 = inf`` is linear), ``k_t = dB/du`` its
  tangent, ``τ`` a relaxation time. Linearised about any preload this is
  ``k_t (1 + i ω τ)``: the Kelvin–Voigt law with loss factor η at ω_ref for ``τ = η/ω_ref``
  (the project's viscous law), on each support's own tangent, at every wheel position.
  So the preloaded, stiff supports travel with the wheel, as in the frozen-ξ receptance.
- Wheel: rigid mass ``M`` under the static load ``Q``; ``M ü_w = Q − F``.
- Contact at ``x_c(t) = x_0 + V t``: ``F = C_c max(δ, 0)^{3/2}``,
  ``δ = u_w − w(x_c) + r(t, x_c)``; F acts on the rail through the w shape functions of
  the element under ``x_c``, and ``w(x_c)`` is read through them.
- Start: the static equilibrium (Newton over the supports' branches) under Q at x_0,
  everything at rest, ``δ_0 = (Q/C_c)^{2/3}``.
- Integration: Newmark average acceleration (β = 1/4, γ = 1/2), implicit; per step the
  supports' branches are iterated to consistency (piecewise-linear Newton, factor per
  branch pattern, cached) and the contact by scalar Newton on
  ``δ + κ C_c δ^{3/2} = δ_free`` (increasing and convex).

Why the supports are nonlinear in time: the project's model linearises each support about
its preload *for the wheel at ξ*; the set of stiff supports moves with the wheel. A
fixed linearisation (one set of tangents) would be right at one position only. Linear
supports (``u_0 = inf``, per-support arrays) remain available for the frozen checks.

Measured with it (for orientation; a test runs the reference, it does not copy these):
smooth rail, 100 kN, the bilinear laws of ``railtrack characteristics``, pad/ballast
η = 0.25/1.0 at 100 Hz (τ = η/(2π·100 Hz)), no rail loss, wheel from above a sleeper;
12 elements per bay, Δt = T_bay/400, 30 settling + 20 analysed bays. Peak amplitudes of
the contact force at V/d and 2V/d:

    pad     80 km/h (38.5 Hz, 77 Hz)    160 km/h (77 Hz, 154 Hz)
    soft    5305.2 N, 267.5 N           2468.5 N, 872.9 N
    medium  5054.0 N, 179.3 N           2431.9 N, 885.6 N
    stiff   4652.2 N,  96.5 N           2295.7 N, 865.7 N

Resolution changes (Δt/2, 8 → 12 elements per bay, a twice longer track, 16 vs 10
settling bays, the two halves of the window) move them by ≤ 1.7e-3 at V/d and ≤ 5.9e-3
at 2V/d (0.05 dB); a rail loss of 0.02 at 100 Hz (Rayleigh) by ≤ 0.5 %. On uniform
supports (the elastic parts) the V/d line at 160 km/h is only 644 N: most of the
parametric excitation comes from the preloaded supports moving with the wheel.

Contents: ``Supports`` / ``linear_supports`` (per-support laws), ``Track`` (assembly,
``static``, ``shape``, ``rail_w``), ``run`` (the time integration), ``energy``,
``harmonics`` (Fourier coefficients over whole periods), ``sleeper_passing_force`` (the
smooth-rail run and its V/d, 2V/d, … lines).

The Hertz constant ``C_c`` is an input (the tests take it from
``reference.hertz_constant_ref``: Love's integrals, not the library's elliptic functions).
"""
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cho_solve_banded, cholesky_banded

from discrete_reference import element_matrices


@dataclass(frozen=True)
class Supports:
    """Per-support constants; every array field is broadcast to the supports.

    pad, ballast : tuple (k_e, k_r, u_0) of floats or arrays
        Bilinear layer laws, N/m, N/m, m (``u_0 = inf``: linear, k_r unused).
    tau_pad, tau_ballast : float or array
        Relaxation times τ = η/ω_ref of the layers' dampers ``τ k_t u̇``, s.
    m_s : float
        Sleeper mass per support, kg.
    """

    pad: tuple
    ballast: tuple
    tau_pad: float
    tau_ballast: float
    m_s: float


def linear_supports(k_p, k_b, c_p, c_b, m_s):
    """Linear supports: pad k_p, c_p and ballast k_b, c_b (N/m, N s/m; floats or arrays
    over the supports k = −n_before … n_after), sleeper m_s (kg). Returns ``Supports``
    with ``u_0 = inf`` and ``τ = c/k`` (the dampers are ``τ k u̇ = c u̇``)."""
    return Supports((k_p, k_p, np.inf), (k_b, k_b, np.inf), c_p / k_p, c_b / k_b, m_s)


def _bilinear(u, law):
    ke, kr, u0 = law
    rig = u > u0
    u0r = np.where(rig, u0, 0.0)  # u_0 = inf (linear) never rigid; keep inf out of R
    R = np.where(rig, ke * u0r + kr * (u - u0r), ke * u)
    kt = np.where(rig, kr, ke)
    return R, kt, rig


_LC = np.linalg.inv(np.vander(np.arange(4) / 3.0, 4, increasing=True))


def lagrange_w(s):
    """Cubic Lagrange basis on (0, 1/3, 2/3, 1) at s ∈ [0, 1] and its s-derivative."""
    return (np.array([1.0, s, s * s, s**3]) @ _LC,
            np.array([0.0, 1.0, 2 * s, 3 * s * s]) @ _LC)


class Track:
    """Assembled FE track (see the module docstring). DOF order: rail DOFs of the
    lagrange3 mesh with each sleeper DOF inserted after its support node (banded)."""

    def __init__(self, rail, bay, supports, n_before, n_after, elements_per_bay=12, *,
                 rayleigh=(0.0, 0.0), ramp_bays=0, ramp_a=0.0, ramp_b=0.0):
        assert elements_per_bay % 2 == 0, "half-bay ends must be nodes"
        self.bay, self.sup = bay, supports
        epb = elements_per_bay
        ne = (n_before + n_after + 1) * epb
        self.h = bay / epb
        self.x_start = -(n_before + 0.5) * bay
        self.x_end = self.x_start + ne * self.h
        self.ne = ne
        xm = self.x_start + (np.arange(ne) + 0.5) * self.h
        t = np.zeros(ne)
        if ramp_bays > 0:
            L = ramp_bays * bay
            t = np.clip(np.maximum((self.x_start + L - xm), (xm - (self.x_end - L))) / L,
                        0.0, 1.0) ** 2
        a_e = rayleigh[0] + ramp_a * t
        b_e = rayleigh[1] + ramp_b * t
        Ke, Me = element_matrices(np.full(ne, self.h), rail, "lagrange3")
        nr = 6 * ne + 2
        self.k_idx = np.arange(-n_before, n_after + 1)
        self.ns = len(self.k_idx)
        snode = (self.k_idx + n_before) * epb + epb // 2  # end-node index of each support
        self.rail_w_of_support = 6 * snode  # rail-order DOF
        # permutation: rail DOF i → key i; sleeper of support j → key 6·snode + 1.5
        keys = np.concatenate([np.arange(nr, dtype=float), 6.0 * snode + 1.5])
        order = np.argsort(keys, kind="stable")
        self.pos = np.empty_like(order)
        self.pos[order] = np.arange(len(order))  # old index → new index
        self.n = nr + self.ns
        self.iw = self.pos[self.rail_w_of_support]  # new index, rail w at supports
        self.iz = self.pos[nr + np.arange(self.ns)]  # new index, sleepers
        dof = 6 * np.arange(ne)[:, None] + np.arange(8)[None, :]
        gi = self.pos[np.broadcast_to(dof[:, :, None], Ke.shape)].ravel()
        gj = self.pos[np.broadcast_to(dof[:, None, :], Ke.shape)].ravel()

        def asm(A):
            return sp.csr_matrix((A.ravel(), (gi, gj)), shape=(self.n, self.n))

        self.K_rail = asm(Ke)
        self.C_rail = asm(a_e[:, None, None] * Me + b_e[:, None, None] * Ke)
        M = asm(Me).tolil()
        for z in self.iz:
            M[z, z] += supports.m_s
        self.M = M.tocsr()
        self.wdof_of_node = self.pos[6 * np.arange(ne + 1)]
        self.eldofs = self.pos[dof[:, [0, 2, 4, 6]]]  # w DOFs of each element's 4 nodes
        self.u = 8  # half bandwidth (checked in _band)
        per_support = lambda law: tuple(np.broadcast_to(np.asarray(v, float), (self.ns,))
                                        for v in law)
        self.law_p, self.law_b = per_support(supports.pad), per_support(supports.ballast)
        self._cache = {}

    # --- supports ---------------------------------------------------------------
    def support_state(self, U):
        """Pad and ballast deflections, forces, tangents, branch flags for state U."""
        up = U[self.iw] - U[self.iz]
        ub = U[self.iz]
        Rp, kp, rp = _bilinear(up, self.law_p)
        Rb, kb, rb = _bilinear(ub, self.law_b)
        return up, ub, Rp, kp, rp, Rb, kb, rb

    def _support_matrix(self, kp, kb):
        iw, iz = self.iw, self.iz
        rows = np.concatenate([iw, iz, iw, iz, iz])
        cols = np.concatenate([iw, iz, iz, iw, iz])
        vals = np.concatenate([kp, kp, -kp, -kp, kb])
        return sp.csr_matrix((vals, (rows, cols)), shape=(self.n, self.n))

    def offsets(self, rp, rb):
        """Constant parts of the affine layer forces on each branch, as a DOF vector."""
        f = np.zeros(self.n)
        ke, kr, u0 = self.law_p
        cp = np.where(rp, (ke - kr) * np.where(rp, u0, 0.0), 0.0)  # R = kr u + (ke − kr) u0
        f[self.iw] += cp
        f[self.iz] -= cp
        ke, kr, u0 = self.law_b
        f[self.iz] += np.where(rb, (ke - kr) * np.where(rb, u0, 0.0), 0.0)
        return f

    def matrices(self, rp, rb):
        """Tangent stiffness and damping of the whole track on the given branches."""
        kp = np.where(rp, self.law_p[1], self.law_p[0])
        kb = np.where(rb, self.law_b[1], self.law_b[0])
        K = self.K_rail + self._support_matrix(kp, kb)
        C = self.C_rail + self._support_matrix(self.sup.tau_pad * kp, self.sup.tau_ballast * kb)
        return K, C

    def _band(self, A):
        A = A.tocoo()
        up = A.row <= A.col
        r, c, v = A.row[up], A.col[up], A.data[up]
        assert np.max(c - r) <= self.u
        ab = np.zeros((self.u + 1, self.n))
        np.add.at(ab, (self.u + r - c, c), v)
        return ab

    def factor(self, rp, rb, a0, a1):
        """Cholesky (banded) of ``a0 M + a1 C + K`` on the branches; cached by pattern."""
        key = (rp.tobytes(), rb.tobytes(), a0, a1)
        hit = self._cache.get(key)
        if hit is None:
            if len(self._cache) > 256:
                self._cache.clear()
            K, C = self.matrices(rp, rb)
            A = K + a1 * C + a0 * self.M if a0 or a1 else K
            hit = (cholesky_banded(self._band(A), lower=False, check_finite=False), K, C)
            self._cache[key] = hit
        return hit

    # --- the moving point -------------------------------------------------------
    def shape(self, x):
        """(dofs (4,), N (4,), dN/dx (4,)) of w at x."""
        s = (x - self.x_start) / self.h
        e = int(min(max(np.floor(s), 0), self.ne - 1))
        N, dN = lagrange_w(s - e)
        return self.eldofs[e], N, dN / self.h

    def rail_w(self, U, x):
        d, N, _ = self.shape(x)
        return float(N @ U[d])

    def static(self, x_force, load, tol=1e-13, max_iter=60):
        """Static equilibrium under ``load`` at ``x_force``: Newton over the branches.
        Returns U (n,) and the support state."""
        d, N, _ = self.shape(x_force)
        f = np.zeros(self.n)
        f[d] += N * load
        rp = np.zeros(self.ns, bool)
        rb = np.zeros(self.ns, bool)
        for _ in range(max_iter):
            L = self.factor(rp, rb, 0.0, 0.0)[0]
            U = cho_solve_banded((L, False), f - self.offsets(rp, rb), check_finite=False)
            st = self.support_state(U)
            if np.array_equal(st[4], rp) and np.array_equal(st[7], rb):
                return U, st
            rp, rb = st[4], st[7]
        raise RuntimeError("static branches did not settle")


def run(track, *, wheel_mass, load, C_c, speed, x0, t_end, dt, roughness=None,
        record_every=1, max_branch_iter=20, constant_force=False):
    """Roll (or hold, ``speed = 0``) the wheel from the static state at ``x0``.

    Parameters
    ----------
    track : Track
    wheel_mass, load, C_c : float
        kg, N (static, downward), N/m^1.5.
    speed : float
        m/s; the contact is at ``x0 + speed·t``.
    t_end, dt : float
        s. Steps ``round(t_end/dt)``.
    roughness : callable ``(t, x) -> r`` (m, positive compressing the contact), optional.
    record_every : int
    constant_force : bool
        Instead of the wheel and the contact: the constant force ``load`` moving at
        ``speed`` (the moving-load problem; ``F`` is then ``load`` throughout).

    Returns
    -------
    dict: ``t``, ``F`` (contact force, N), ``w`` (rail at the contact, m), ``u_w`` (wheel,
    m), ``x`` (contact position), ``delta``, ``wx`` (rail slope at the contact);
    ``w_static`` (rail at x0, static), ``branch_chatter`` (steps whose branch iteration
    did not settle in ``max_branch_iter``: a support sitting on its kink, where both
    branches give nearly the same force; the last iterate is kept), ``final`` (U, U̇, Ü, u_w, u̇_w at the end), ``moving_work``: the work
    ``−∫ F ḃ(x_c)ᵀU dt`` of the moving contact point (b the shape vector), summed per step
    as ``−½[F_{n+1} (b_{n+1} − b_n)ᵀU_n + F_n (b_{n+1} − b_n)ᵀU_{n+1}]`` (J): undamped
    and with linear supports, ``energy`` changes by exactly this (Newmark's trapezoidal
    balance) up to the trapezoid error of the Hertz potential.
    """
    n_steps = int(round(t_end / dt))
    a0, a1 = 4.0 / dt**2, 2.0 / dt
    U, st = track.static(x0, load)
    V = np.zeros(track.n)
    A = np.zeros(track.n)
    rp, rb = st[4], st[7]
    rfun = (lambda t, x: 0.0) if roughness is None else roughness
    w0 = track.rail_w(U, x0)
    delta0 = (load / C_c) ** (2 / 3)
    uw = w0 + delta0 - rfun(0.0, x0)
    vw = aw = 0.0
    F = load
    nrec = n_steps // record_every + 1
    rec = {k: np.empty(nrec) for k in ("t", "F", "w", "u_w", "x", "delta", "wx")}
    d, N, dN = track.shape(x0)
    dp, Np = d, N

    def store(i, t, x, F, w, uw, delta, wx):
        for k, v in zip(("t", "F", "w", "u_w", "x", "delta", "wx"), (t, F, w, uw, x, delta, wx)):
            rec[k][i] = v

    store(0, 0.0, x0, F, w0, uw, delta0, float(dN @ U[d]))
    chatter = 0
    work = 0.0
    kw = dt * dt / (4 * wheel_mass)
    for n in range(1, n_steps + 1):
        t = n * dt
        x = x0 + speed * t
        d, N, dN = track.shape(x)
        b = np.zeros(track.n)
        b[d] = N
        hist_m = a0 * U + (4.0 / dt) * V + A
        hist_c = a1 * U + V
        # wheel: u_w(F) = p_w − kw F
        p_w = uw + dt * vw + 0.25 * dt * dt * (aw + load / wheel_mass)
        r = rfun(t, x)
        for it in range(max_branch_iter):
            L, K, C = track.factor(rp, rb, a0, a1)
            rhs = track.M @ hist_m + C @ hist_c - track.offsets(rp, rb)
            sol = cho_solve_banded((L, False), np.column_stack([rhs, b]), check_finite=False)
            u_free, g = sol[:, 0], sol[:, 1]
            dfree = p_w - N @ u_free[d] + r
            kap = kw + N @ g[d]
            # δ + κ C_c δ^{3/2} = δ_free: Newton from above (convex, increasing)
            if constant_force:
                dl = delta0
            elif dfree <= 0:
                dl = dfree
            else:
                dl = min(dfree, (dfree / (kap * C_c)) ** (2 / 3))
                for _ in range(60):
                    s = np.sqrt(dl)
                    res = dl + kap * C_c * dl * s - dfree
                    step = res / (1 + 1.5 * kap * C_c * s)
                    dl -= step
                    if abs(step) <= 1e-15 * dfree:
                        break
            Fn = load if constant_force else C_c * max(dl, 0.0) ** 1.5
            Un = u_free + g * Fn
            st = track.support_state(Un)
            if np.array_equal(st[4], rp) and np.array_equal(st[7], rb):
                break
            rp, rb = st[4], st[7]
        else:
            chatter += 1
        # −∫ F ḃᵀU dt over the step, in the cross form that Newmark's energy balance has
        work -= 0.5 * (Fn * (N @ U[d] - Np @ U[dp]) + F * (N @ Un[d] - Np @ Un[dp]))
        F = Fn
        An = a0 * (Un - U) - (4.0 / dt) * V - A
        V = V + 0.5 * dt * (A + An)
        U, A = Un, An
        awn = (load - F) / wheel_mass
        vw = vw + 0.5 * dt * (aw + awn)
        uw = p_w - kw * F
        aw = awn
        dp, Np = d, N
        if n % record_every == 0:
            store(n // record_every, t, x, F, float(N @ U[d]), uw, dl, float(dN @ U[d]))
    rec["w_static"] = w0
    rec["branch_chatter"] = chatter
    rec["moving_work"] = work
    rec["final"] = (U, V, A, uw, vw)
    return rec


def energy(track, U, V, uw, vw, wheel_mass, load, C_c, delta):
    """Mechanical energy of the undamped, linear-support system (supports with u_0 = inf
    only): ``½VᵀMV + ½UᵀKU + ½M v_w² + (2/5) C_c δ^{5/2} − Q u_w``, J."""
    rp = np.zeros(track.ns, bool)
    K, _ = track.matrices(rp, rp)
    return (0.5 * V @ (track.M @ V) + 0.5 * U @ (K @ U) + 0.5 * wheel_mass * vw**2
            + 0.4 * C_c * max(delta, 0.0) ** 2.5 - load * uw)


def harmonics(t, y, f0, orders, t_from, n_periods):
    """Fourier coefficients ``c_n = (2/T) ∫ y e^{−i 2π n f0 t} dt`` over exactly
    ``n_periods`` periods of ``f0`` from ``t_from`` (trapezoid on the record, which must
    hold an integer number of samples per period). Returns complex (len(orders),): the
    harmonic's peak amplitude and phase, N."""
    T = n_periods / f0
    m = (t >= t_from - 1e-12) & (t <= t_from + T + 1e-12)
    tt, yy = t[m], y[m]
    dt = tt[1] - tt[0]
    assert abs((len(tt) - 1) * dt - T) < 1e-6 * T, "the window must be whole steps"
    w = np.full(len(tt), dt)
    w[0] = w[-1] = 0.5 * dt
    return np.array([2 / T * np.sum(w * yy * np.exp(-2j * np.pi * k * f0 * tt)) for k in orders])


def sleeper_passing_force(rail, bay, supports, *, wheel_mass, load, C_c, speed,
                          n_settle=10, n_analyse=12, elements_per_bay=8, steps_per_bay=200,
                          margin_bays=10, ramp_bays=5, orders=(1, 2), x0=0.0,
                          rayleigh=(0.0, 0.0)):
    """Contact force on a smooth rail at the sleeper-passing harmonics n V/d.

    The wheel starts from the static state at ``x0`` (0: above a sleeper), rolls over
    ``n_settle`` bays (the start transient decays) and then ``n_analyse`` bays, whose
    record gives ``harmonics`` at ``n V/d``. The track has ``margin_bays`` bays (then the
    absorbing ramp of ``ramp_bays`` bays: Rayleigh a → 2π·100·0.5 s⁻¹, b → 0.5/(2π·1000) s)
    before the start and after the end of the roll.

    Returns dict: ``amplitude`` (complex, len(orders), N: peak amplitude and phase of
    F's harmonic), ``halves`` (2, len(orders)): the same from each half of the window (their
    difference estimates what is left of the transient and of reflections), ``record``
    (the ``run`` output), ``track``.
    """
    n_bays = n_settle + n_analyse
    tr = Track(rail, bay, supports, margin_bays + ramp_bays, n_bays + margin_bays + ramp_bays,
               elements_per_bay, rayleigh=rayleigh, ramp_bays=ramp_bays,
               ramp_a=2 * np.pi * 100 * 0.5, ramp_b=0.5 / (2 * np.pi * 1000))
    T = bay / speed
    rec = run(tr, wheel_mass=wheel_mass, load=load, C_c=C_c, speed=speed, x0=x0,
              t_end=n_bays * T, dt=T / steps_per_bay)
    f0 = 1.0 / T
    amp = harmonics(rec["t"], rec["F"], f0, orders, n_settle * T, n_analyse)
    h = n_analyse // 2
    halves = np.array([harmonics(rec["t"], rec["F"], f0, orders, (n_settle + i * h) * T, h)
                       for i in (0, 1)])
    return {"amplitude": amp, "halves": halves, "record": rec, "track": tr}


def moving_load_lines(rail, bay, supports, *, load, speed, n_settle=10, n_analyse=6,
                      elements_per_bay=6, steps_per_bay=100, margin_bays=8, ramp_bays=4,
                      orders=(1, 2), n_static=48):
    """The rail under a constant force ``load`` moving at ``speed`` on the smooth track,
    against the same track's quasi-static deflection under the force.

    Returns dict: ``moving`` (complex, len(orders), m: the harmonics n V/d of the rail
    displacement under the moving force, from a ``run`` with ``constant_force``, settled
    and analysed as in :func:`sleeper_passing_force`) and ``static`` (the Fourier
    coefficients, same convention, of ``w0(ξ)`` from ``Track.static`` at ``n_static``
    positions per bay: the V → 0 limit).
    """
    n_bays = n_settle + n_analyse
    tr = Track(rail, bay, supports, margin_bays + ramp_bays, n_bays + margin_bays + ramp_bays,
               elements_per_bay, ramp_bays=ramp_bays, ramp_a=2 * np.pi * 100 * 0.5,
               ramp_b=0.5 / (2 * np.pi * 1000))
    T = bay / speed
    rec = run(tr, wheel_mass=1.0, load=load, C_c=1.0, speed=speed, x0=0.0,
              t_end=n_bays * T, dt=T / steps_per_bay, constant_force=True)
    moving = harmonics(rec["t"], rec["w"], 1 / T, orders, n_settle * T, n_analyse)
    xi = np.arange(n_static) / n_static
    w0 = np.array([tr.rail_w(tr.static(x * bay, load)[0], x * bay) for x in xi])
    static = np.array([2 * np.mean(w0 * np.exp(-2j * np.pi * m * xi)) for m in orders])
    return {"moving": moving, "static": static}
