"""Second, frequency-domain reference for the sleeper-passing excitation: a wheel rolling
at constant speed on the infinite periodic track (identical linear supports), by harmonic
balance over the harmonics of V/d with the moving Green's function of the periodic track.

Used only by the tests; imports nothing of railtrack (the lattice sums of
``discrete_reference_periodic``). Plain floats, arrays and callables in.

Moving Green's function
-----------------------
Load ``P e^{iωt}`` at ``x = V t`` (over a support at t = 0) on the beam on supports
``s(ν)`` at ``x_k = k d``. The track is invariant under x → x + d, so the rail under the
load is ``w(t) = P Σ_m A_m(ω) e^{i(ω + mΩ)t}``, ``Ω = 2πV/d``. With the free-beam
operator ``D(κ; ν)`` and the lattice sum ``L(κ; ν) = (1/d) Σ_n 1/D(κ + 2πn/d; ν)`` (both as
in ``discrete_reference_periodic``), the periodic track's receptance is
``α(x, x') = (1/2π)∫ e^{iκ(x−x')}/D dκ − (1/2πd)∫dκ S(κ) e^{iκ_m x}e^{−iκx'}/(D(κ_m)D(κ))``
summed over m (κ_m = κ + 2πm/d, ``S = s/(1 + s L)``); putting ``x' = Vt'``, ``x = Vt`` and
integrating over t' (the load from t' = −∞) gives, with the Doppler-shifted frequency
``ν = ω − Vκ``,

    A_m(ω) = (1/2π) ∫ dκ [ δ_m0 / D(κ; ν) − S(κ; ν) / (d D(κ_m; ν) D(κ; ν)) ].

At V = 0, Σ_m A_m(ω) is the point receptance above a support (checked). The integral is
the midpoint rule on |κ| ≤ ``kmax`` (the integrand falls as κ⁻² beyond the first
Brillouin zones; the κ⁻² tail of the free term is added in closed form). The rail's
damping is viscous: ``E, G → E(1 + iνb), G(1 + iνb)`` (Rayleigh b), defined at negative
ν too; the supports ``s(ν)`` must be given for negative ν (Hermitian: s(−ν) = conj s(ν)).

Harmonic balance (smooth rail, linearised Hertz spring ``k_H``, rigid wheel M)
-----------------------------------------------------------------------------
Contact force ``F = Q + Σ_{k≠0} F_k e^{ikΩt}``; rail under the wheel
``W_k = Σ_n A_{k−n}(nΩ) F_n`` (n = 0: the load Q), wheel ``U_k = F_k/(M k²Ω²)``,
``F_k = k_H (U_k − W_k)``:

    (1/k_H − 1/(M k²Ω²)) F_k + Σ_{n≠0} A_{k−n}(nΩ) F_n = −A_k(0) Q,   0 < |k| ≤ K,

with ``A_m(−ω) = conj A_{−m}(ω)``. The nonlinear Hertz law is handled by
alternating frequency–time iteration (``hertz="nonlinear"``): ``δ(t) = δ0 + u − w``,
``F = C_c δ^{3/2}``, Newton-like updates with the linear operator above.
"""
import numpy as np

from discrete_reference_periodic import _g, _pf


def _operator(kap, nu, rail, fac):
    """D(κ; ν) of the free beam (Timoshenko or EB), elementwise."""
    EI = rail.EI * fac
    if rail.GAk is None:
        return EI * kap**4 - rail.m * nu**2
    G = rail.GAk * fac
    k2 = kap**2
    rI = rail.rhoI * nu**2
    return G * k2 * (EI * k2 - rI) / (EI * k2 + G - rI) - rail.m * nu**2


def moving_receptance(omega, orders, rail, bay, supports, speed, *, b=0.0, kmax=400.0,
                      dk=0.002, chunk=200000):
    """``A_m(ω)`` (see the module docstring) for one ω (rad/s) and the orders m.

    Parameters
    ----------
    omega : float, rad/s
    orders : sequence of int
    rail : discrete_reference.Rail (its ``eta`` is not used: the rail is viscous, b)
    bay : float, m
    supports : callable ``s(ν) -> complex`` on arrays of ν (rad/s), N/m, for ν of both
        signs.
    speed : float, m/s
    b : float
        Rayleigh stiffness coefficient of the rail, s.
    kmax, dk : float
        Integration range and step in κ, rad/m.

    Returns complex array (len(orders),), m/N.
    """
    orders = list(orders)
    n = int(np.ceil(2 * kmax / dk))
    out = np.zeros(len(orders), dtype=complex)
    for start in range(0, n, chunk):
        i = np.arange(start, min(n, start + chunk))
        kap = -kmax + (i + 0.5) * (2 * kmax / n)
        nu = omega - speed * kap
        fac = 1 + 1j * nu * b
        r, c = _pf(nu, rail, factor=fac)
        L = np.sum(c * _g(0.0, kap, r, bay), axis=0)
        s = supports(nu)
        S = s / (1 + s * L)
        D0 = _operator(kap, nu, rail, fac)
        for j, m in enumerate(orders):
            Dm = D0 if m == 0 else _operator(kap + 2 * np.pi * m / bay, nu, rail, fac)
            f = -S / (bay * Dm * D0)
            if m == 0:
                f = f + 1 / D0
            out[j] += np.sum(f) * (2 * kmax / n)
    if 0 in orders and rail.GAk is not None:
        # free term beyond ±kmax: 1/D → 1/((κGA(1 + iνb) − m V²... ) κ²); leading order
        # κGA κ² for |κ| ≫ sqrt(κGA/EI), with ν = ω − Vκ
        for sgn in (1, -1):
            fac = 1 + 1j * (omega - speed * sgn * kmax) * b
            G = rail.GAk * fac * (1 - rail.rhoI * speed**2 / rail.EI) - rail.m * speed**2
            out[orders.index(0)] += 1 / (G * kmax)
    return out / (2 * np.pi)


def harmonic_balance(rail, bay, supports, *, speed, wheel_mass, load, C_c, b=0.0,
                     n_harm=6, hertz="linear", kmax=400.0, dk=0.002, n_time=256,
                     tol=1e-10, max_iter=50, green_speed=None, static_green_speed=None):
    """Steady contact force on a smooth rail at the sleeper-passing harmonics.

    ``green_speed`` / ``static_green_speed`` (m/s, default ``speed``): the speed of the
    moving Green's function in the dynamic terms ``A_{k−n}(nΩ)``, n ≠ 0, and in the static
    load's term ``A_k(0) Q`` (Ω stays ``2πV/d``). Near 0 (e.g. 1e-4 m/s) they are the
    frozen receptance's Fourier coefficients over the bay: the structure of a model that
    takes the track under the wheel as frozen at its current place.

    Returns dict: ``F`` complex (n_harm,) — the peak-amplitude phasors of harmonics
    1…n_harm of ``F(t) = Q + Σ Re(F_k e^{ikΩt})`` (the convention of
    ``moving_wheel_reference.harmonics``), ``A`` the table of ``A_m(nΩ)``.
    """
    K = n_harm
    Om = 2 * np.pi * speed / bay
    ks = [k for k in range(-K, K + 1) if k != 0]
    orders = list(range(-2 * K, 2 * K + 1))
    def table(vg):
        A = {}
        for n in range(0, K + 1):
            a = moving_receptance(n * Om, orders, rail, bay, supports, vg, b=b, kmax=kmax,
                                  dk=dk)
            for m, v in zip(orders, a):
                A[m, n] = v
                A[-m, -n] = np.conj(v)
        return A

    vd = speed if green_speed is None else green_speed
    vs = speed if static_green_speed is None else static_green_speed
    A = table(vd)
    A_static = A if vs == vd else table(vs)
    kH = 1.5 * C_c ** (2 / 3) * load ** (1 / 3)
    Amat = np.array([[A[k - n, n] for n in ks] for k in ks])  # W_k from F_n, n ≠ 0
    wq = np.array([A_static[k, 0] for k in ks]) * load  # W_k from the static load
    wheel = np.array([1 / (wheel_mass * (k * Om) ** 2) for k in ks])
    lin = np.diag(1 / kH - wheel) + Amat
    Fk = np.linalg.solve(lin, -wq)
    if hertz == "nonlinear":
        # AFT: residual R_k = F_k − [C_c δ(t)^{3/2}]_k with δ = δ0 + U − W (k ≠ 0; the
        # mean force is Q, the wheel's mean position absorbs the mean of δ: u_0 free)
        t = np.arange(n_time) / n_time * 2 * np.pi / Om
        E = np.exp(1j * np.outer(ks, Om * t))  # (2K, n_time)
        d0 = (load / C_c) ** (2 / 3)
        u0 = 0.0
        for _ in range(max_iter):
            U = wheel * Fk
            W = Amat @ Fk + wq
            dlt = d0 + u0 + np.real(np.sum((U - W)[:, None] * E, axis=0))
            Ft = C_c * np.maximum(dlt, 0.0) ** 1.5
            # the mean of F must be Q: update u0 by the mean residual (tangent k_H)
            rmean = Ft.mean() - load
            Fh = (E.conj() @ Ft) / n_time  # complex amplitude of e^{ikΩt}, k ∈ ks
            R = Fk - Fh
            if np.max(np.abs(R)) < tol * load and abs(rmean) < tol * load:
                break
            # Newton-like step: the Jacobian of R at small amplitude is k_H · lin
            Fk = Fk - np.linalg.solve(kH * lin, R)
            u0 -= rmean / kH
    Fpos = np.array([Fk[ks.index(k)] for k in range(1, K + 1)])
    return {"F": 2 * Fpos, "A": A, "kH": kH}
