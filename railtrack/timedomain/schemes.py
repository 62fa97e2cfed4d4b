"""The coupling schemes' stepping loops (``scheme=`` of :func:`railtrack.timedomain.cosim.simulate`;
the guard rails of :mod:`railtrack.timedomain.stepmap` apply to all):

``hermite`` (default; implicit, fourth order in the force, stable up to 2e-2 s)
    Over each step the force is the cubic Hermite polynomial matching force and force rate
    at both ends. It reaches the FMU as a Taylor cubic about the step start (inputs
    ``contact_force`` and ``contact_force_rate``, ``_rate2``, ``_rate3``), so the track's
    response is exact; the wheel ``M ü = Q − F`` is integrated exactly for it. The end
    values ``(F1, Ḟ1)`` are unknown: the Hertz law and its rate are imposed at the step end,
    ``F1 = C_c δ1^{3/2}``, ``Ḟ1 = (3/2) C_c δ1^{1/2} δ̇1``, a 2×2 system reduced to one
    safeguarded Newton iteration in ``s = δ1^{1/2}``. The end compression is affine in
    ``(F1, Ḟ1)``; that map is obtained through FMI only: the track's sensitivities to the four
    Taylor coefficients are identified once per step size (steps from the equilibrium state,
    restored with FMU get/set state), and each step's free response is probed (a step with
    the step's start force held, rolled back with get/set state) before the real step is
    taken, so the sensitivities carry only the change within the step (exact for a linear
    track; a load-following track is linear about its filtered load, not the static one).
    Loss of contact and impact: a step whose end is out of contact, whose cubic dips below
    zero, or whose free flight meets the rail again is halved recursively (down to
    ``h/2^12``), so contact loss and recontact are resolved within the step; the force is
    never negative.
``midpoint`` (explicit, second order)
    The compression predicted at mid-step from the wheel and rail velocities
    (``δ0 + (Δu + h/2 u') − (Δw + h/2 w') + r(t + h/2)``), its Hertz force held over the step.
``explicit`` (explicit, first order)
    The Hertz force of the compression at the step start, held over the step.
"""
import math

import numpy as np

from ..errors import RailtrackError

__all__ = ["wheel_step", "MAX_DEPTH"]

MAX_DEPTH = 12  # event bisection: contact loss and recontact located to h/4096


def wheel_step(u, v, force, load, mass, h):
    """Rigid wheel ``M ü = Q − F`` over one step with ``force`` held: exact, ``(u, v)`` after.

    ``u`` (m) and ``v`` (m/s) at the step's start, ``force`` F and ``load`` Q in N, ``mass``
    M in kg, step ``h`` in s (docs/model.md section 7). Used by the held-force schemes and
    by the hermite scheme's free flight; tested against the closed form in tests/test_wheel.py.
    """
    acc = (load - force) / mass
    return u + h * v + 0.5 * h * h * acc, v + h * acc


def _held(track, rough_at, n, h, M, Q, C_c, delta0, scheme, rec, progress, report):
    """The explicit schemes: the force of the (predicted) compression held over the step."""
    midpoint = scheme == "midpoint"
    t_half = np.arange(2 * n + 1) * (h / 2)
    grid = rough_at(t_half)[0]
    r_nodes = grid[::2]
    r_pred = grid[1::2] if midpoint else r_nodes[:-1]
    half = 0.5 * h if midpoint else 0.0
    # totals: the wheel centre sits the contact approach δ0 below the rail surface
    wk, wvk = track.w0, 0.0
    uk, vk = track.w0 + delta0, 0.0
    for k in range(n):
        d = (uk + half * vk) - (wk + half * wvk) + r_pred[k]  # = δ0 + Δu - Δw + r
        F = C_c * d * math.sqrt(d) if d > 0.0 else 0.0
        rec.note(F, d <= 0.0)
        rec.contact(k * h, d <= 0.0)
        rec.row(k, (k * h, F, uk, wk, vk, wvk, r_nodes[k]))
        wk, wvk = track.step(k * h, h, F)
        uk, vk = wheel_step(uk, vk, F, Q, M, h)
        if progress is not None and (k + 1) % report == 0:
            progress(k + 1)
    d = uk - wk + r_nodes[n]
    F = C_c * d ** 1.5 if d > 0 else 0.0
    rec.note(F, d <= 0)
    rec.row(n, (n * h, F, uk, wk, vk, wvk, r_nodes[n]))


# Taylor coefficients (ΔF, Ḟ, F̈, F⃛) of the Hermite cubic = T0 (ΔF0, Ḟ0) + T1 (ΔF1, Ḟ1)
def _hermite_maps(h):
    T0 = np.array([[1.0, 0.0], [0.0, 1.0], [-6 / h ** 2, -4 / h], [12 / h ** 3, 6 / h ** 2]])
    T1 = np.array([[0.0, 0.0], [0.0, 0.0], [6 / h ** 2, -2 / h], [-12 / h ** 3, 6 / h ** 2]])
    return T0, T1


def _identify(track, h, Q, w0):
    """Sensitivities (2, 4) of the end rail displacement and velocity to the Taylor
    coefficients of the dynamic force, through the FMU: steps from the equilibrium state
    (linear track), the current state restored afterwards."""
    track.checkpoint()
    S = np.empty((2, 4))
    for j in range(4):
        scale = Q / h ** j * math.factorial(j)  # each probe about Q over the step
        for _ in range(2):  # second pass rescaled so the response is far above rounding
            track.to_equilibrium()
            u = [Q, 0.0, 0.0, 0.0]
            u[j] += scale
            w, wv = track.step(0.0, h, *u)
            dw = w - w0
            if abs(dw) >= 1e-4:
                break
            scale *= 1e-3 / max(abs(dw), 1e-300)
        S[:, j] = dw / scale, wv / scale
    track.rollback()
    return S


class _HermiteStep:
    """Per-step-size constants of the implicit Hermite step: the end compression and its
    rate are ``p + a ΔF1 + b Ḟ1`` and ``q + c ΔF1 + e Ḟ1``."""

    def __init__(self, S, h, M):
        T0, T1 = _hermite_maps(h)
        inv = -1.0 / M  # wheel: Δu'' = -ΔF/M, exact for the polynomial force
        Wu = inv * np.array([h ** 2 / 2, h ** 3 / 6, h ** 4 / 24, h ** 5 / 120])
        Wv = inv * np.array([h, h ** 2 / 2, h ** 3 / 6, h ** 4 / 24])
        Kd, Kv = Wu - S[0], Wv - S[1]
        # Python floats: the per-step arithmetic is scalar
        self.h, self.T0, self.T1 = h, T0.tolist(), T1.tolist()
        self.Wu, self.Wv = Wu.tolist(), Wv.tolist()
        (self.a, self.b), (self.c, self.e) = (Kd @ T1).tolist(), (Kv @ T1).tolist()
        # the free response holds the force at the step's start value, not at Q: the track's
        # part of a constant ΔF0 is in it, and S is used for the in-step change only (a
        # load-following track is linear about its filtered load, not about Q: with S ΔF0
        # at 1 ms it settled 4.4e-4 off the static curve)
        kd0, kv0 = Kd @ T0, Kv @ T0
        kd0[0] += S[0, 0]
        kv0[0] += S[1, 0]
        self.kd0, self.kv0 = kd0.tolist(), kv0.tolist()


def _hermite(track, rough_at, n, h, M, Q, C_c, delta0, scheme, rec, progress, report,
             master=None):
    """The implicit cubic Hermite coupling (module docstring).

    ``master``: a factory of the compiled regular step
    (:func:`railtrack.timedomain.compiled.hermite_master`), or ``None`` for this loop in
    Python alone. The compiled loop takes the regular steps (the same arithmetic as the
    inline step below) and hands every other step to :func:`advance` here.
    """
    w0 = track.w0
    consts = {}

    def const(hs):
        c = consts.get(hs)
        if c is None:
            c = consts[hs] = _HermiteStep(_identify(track, hs, Q, w0), hs, M)
        return c

    nodes = np.arange(n + 1) * h
    r_arr, dr_arr = rough_at(nodes)
    r_nodes, dr_nodes = r_arr.tolist(), dr_arr.tolist()
    # state, dynamic parts: wheel du, dv; rail dw, dwv; force F (total), rate G
    st = {"du": 0.0, "dv": 0.0, "dw": 0.0, "dwv": 0.0, "F": Q, "G": 0.0,
          "r": r_nodes[0], "dr": dr_nodes[0]}
    rec.note(Q, False)

    def solve(k, p, q):
        """End values (F1, Ḟ1) with the contact closed at the end, or None when it is open.

        With ``s = δ1^{1/2}`` and ``y = δ̇1`` the two end conditions are linear in ``y``;
        eliminating it leaves the quartic ``c4 s⁴ + c3 s³ + s² + c1 s + c0 = 0`` (no pole),
        solved by Newton from the previous ``s`` (the root the solution continues), with
        all roots as the fallback.
        """
        a, b, c, e = k.a, k.b, k.c, k.e
        P = p - a * Q  # compression at the end with zero end force and rate
        if P <= 0.0:
            return None
        E, Bc, qq = 1.5 * e * C_c, 1.5 * b * C_c, q - c * Q
        c4, c3, c1, c0 = C_c * (a * E - Bc * c), -(a * C_c + E), E * P - Bc * qq, -P
        s = (st["F"] / C_c) ** (1 / 3) if st["F"] > 0 else math.sqrt(P)
        for _ in range(50):
            val = (((c4 * s + c3) * s + 1.0) * s + c1) * s + c0
            der = ((4 * c4 * s + 3 * c3) * s + 2.0) * s + c1
            step = val / der if der != 0.0 else math.inf
            s_new = s - step
            if not (s_new > 0.0 and math.isfinite(s_new)):
                break
            if abs(step) <= 4e-16 * s:
                s = s_new
                break
            s = s_new
        else:
            s = -1.0
        if not (s > 0.0 and abs((((c4 * s + c3) * s + 1.0) * s + c1) * s + c0) <= 1e-12 * P):
            roots = np.roots([c4, c3, 1.0, c1, c0])
            real = roots[(np.abs(roots.imag) <= 1e-9 * np.abs(roots)) & (roots.real > 0)].real
            if real.size == 0:
                raise RailtrackError("the implicit contact solve found no end state")
            s0 = (st["F"] / C_c) ** (1 / 3) if st["F"] > 0 else math.sqrt(P)
            s = float(real[np.argmin(np.abs(real - s0))])
        beta2, beta1 = 1.0 - E * s, -Bc * s  # y from the better conditioned equation
        if abs(beta2) >= abs(beta1):
            y = (qq + c * C_c * s ** 3) / beta2
        else:
            y = -(s * s - P - a * C_c * s ** 3) / beta1
        return float(C_c * s ** 3), float(1.5 * C_c * s * y)

    def cubic_min(F0, G0, a2, a3, hs):
        """Smallest value of F0 + G0 τ + a2 τ²/2 + a3 τ³/6 on [0, hs]."""
        cand = [hs]
        A, B, C = a3 / 2, a2, G0  # F'(τ) = A τ² + B τ + C
        if A != 0.0:
            disc = B * B - 4 * A * C
            if disc >= 0:
                sq = math.sqrt(disc)
                cand += [(-B - sq) / (2 * A), (-B + sq) / (2 * A)]
        elif B != 0.0:
            cand.append(-C / B)
        vals = [F0 + tt * (G0 + tt * (a2 / 2 + tt * a3 / 6)) for tt in cand if 0 < tt <= hs]
        return min(vals + [F0])

    def advance(t, hs, r1, dr1, depth):
        """Advance the coupled state over [t, t + hs]; False when the contact was open."""
        k = const(hs)
        F0, G0 = st["F"], st["G"]
        du, dv = st["du"], st["dv"]
        in_contact = F0 > 0.0
        track.checkpoint()
        # free response (the start force held over the step) and the rolled-back FMU
        wf, wvf = track.step(t, hs, F0 if in_contact else 0.0)
        dwf = wf - w0
        if in_contact:
            track.rollback()
            f0 = (F0 - Q, G0)
            p = delta0 + du + dv * hs - dwf + r1 + k.kd0[0] * f0[0] + k.kd0[1] * f0[1]
            q = dv - wvf + dr1 + k.kv0[0] * f0[0] + k.kv0[1] * f0[1]
            sol = solve(k, p, q)
            ok = sol is not None
            if ok:
                F1, G1 = sol
                dF1 = F1 - Q
                a2 = k.T0[2][0] * f0[0] + k.T0[2][1] * G0 + k.T1[2][0] * dF1 + k.T1[2][1] * G1
                a3 = k.T0[3][0] * f0[0] + k.T0[3][1] * G0 + k.T1[3][0] * dF1 + k.T1[3][1] * G1
                ok = cubic_min(F0, G0, a2, a3, hs) >= -1e-12 * Q
            if not ok and depth < MAX_DEPTH:
                return _split(t, hs, depth)
            ok = sol is not None  # finest level: a cubic dipping below zero is accepted
            if not ok:  # finest level: the contact opens at the end of this substep
                rec.contact(t + hs, True)
                F1 = G1 = 0.0
                dF1 = -Q
                a2 = k.T0[2][0] * f0[0] + k.T0[2][1] * G0 + k.T1[2][0] * dF1
                a3 = k.T0[3][0] * f0[0] + k.T0[3][1] * G0 + k.T1[3][0] * dF1
            u = (f0[0], G0, a2, a3)
            w1, wv1 = track.step(t, hs, F0, G0, a2, a3)
            st["du"] = du + dv * hs + sum(x * y for x, y in zip(k.Wu, u))
            st["dv"] = dv + sum(x * y for x, y in zip(k.Wv, u))
            st["dw"], st["dwv"], st["F"], st["G"] = w1 - w0, wv1, F1, G1
            st["r"], st["dr"] = r1, dr1
            return ok
        # free flight: F = 0 over the step, exact; the probe is the step
        du1, dv1 = wheel_step(du, dv, 0.0, Q, M, hs)
        d1 = delta0 + du1 - dwf + r1
        dd1 = dv1 - wvf + dr1
        d0 = delta0 + du - st["dw"] + st["r"]
        dd0 = dv - st["dwv"] + st["dr"]
        if d1 > 0 or _hermite_max(d0, dd0, d1, dd1, hs) > 0:  # meets the rail in the step
            track.rollback()
            if depth < MAX_DEPTH:
                return _split(t, hs, depth)
            rec.contact(t, False)
            st["F"], st["G"] = 1e-300, 0.0  # finest level: contact from the step start
            return advance(t, hs, r1, dr1, depth)
        st["du"], st["dv"], st["dw"], st["dwv"] = du1, dv1, dwf, wvf
        st["r"], st["dr"] = r1, dr1
        return False

    def _split(t, hs, depth):
        half = 0.5 * hs
        rm, drm = rough_at(t + half)
        ok1 = advance(t, half, rm[0], drm[0], depth + 1)
        r2, dr2 = rough_at(t + hs)
        ok2 = advance(t + half, half, r2[0], dr2[0], depth + 1)
        return ok1 and ok2

    # the regular step (in contact at both ends, cubic non-negative) inline, with local
    # floats; anything else goes through advance(), which splits the step
    tstep, ckpt, rback = track.step, track.checkpoint, track.rollback
    k0 = const(h)
    # a time-varying track (a rolling wheel, railtrack.timedomain.rolling) gives the step's
    # constants at each step's end time: (a, b, c, e, kd0, kv0) of its sensitivities there
    table = getattr(track, "hermite_table", None)
    vary = table(h, lambda S: _HermiteStep(S, h, M)) if table is not None else None
    a, b, c, e = k0.a, k0.b, k0.c, k0.e
    E, Bc = 1.5 * e * C_c, 1.5 * b * C_c
    c4, c3 = C_c * (a * E - Bc * c), -(a * C_c + E)
    (kd00, kd01), (kv00, kv01) = k0.kd0, k0.kv0
    (t20, t21), (t30, t31) = k0.T0[2], k0.T0[3]
    (u20, u21), (u30, u31) = k0.T1[2], k0.T1[3]
    Wu0, Wu1, Wu2, Wu3 = k0.Wu
    Wv0, Wv1, Wv2, Wv3 = k0.Wv
    F, G, du, dv, dw, dwv = Q, 0.0, 0.0, 0.0, 0.0, 0.0
    s_prev = (Q / C_c) ** (1 / 3)
    fast = None
    if master is not None and vary is None:
        fast = master(k0, h, Q, C_c, delta0, w0, (E, Bc, c4, c3), r_arr, dr_arr, rec)
    kstep = 0
    while kstep < n:
        if fast is not None:  # regular steps up to the next progress report, compiled
            stop = min(n, (kstep // report + 1) * report)
            kstep, (F, G, du, dv, dw, dwv, s_prev) = fast(kstep, stop,
                                                          (F, G, du, dv, dw, dwv, s_prev))
            if kstep == stop:
                if progress is not None and kstep % report == 0:
                    progress(kstep)
                continue
        t = kstep * h
        rec.row(kstep, (t, F, w0 + delta0 + du, w0 + dw, dv, dwv, r_nodes[kstep]))
        r1, dr1 = r_nodes[kstep + 1], dr_nodes[kstep + 1]
        done = False
        if vary is not None:
            a, b, c, e, kd00, kd01, kv00, kv01 = vary(t + h)
            E, Bc = 1.5 * e * C_c, 1.5 * b * C_c
            c4, c3 = C_c * (a * E - Bc * c), -(a * C_c + E)
        if F > 0.0 and fast is None:  # (the compiled loop found this step not regular)
            ckpt()
            wf, wvf = tstep(t, h, F)
            rback()
            f00 = F - Q
            P = (delta0 + du + dv * h - (wf - w0) + r1 + kd00 * f00 + kd01 * G) - a * Q
            if P > 0.0:
                qq = dv - wvf + dr1 + kv00 * f00 + kv01 * G - c * Q
                c1, c0 = E * P - Bc * qq, -P
                x = s_prev
                for _ in range(30):
                    val = (((c4 * x + c3) * x + 1.0) * x + c1) * x + c0
                    stp = val / (((4 * c4 * x + 3 * c3) * x + 2.0) * x + c1)
                    x -= stp
                    if abs(stp) <= 4e-16 * x:
                        break
                if x > 0.0 and abs((((c4 * x + c3) * x + 1.0) * x + c1) * x + c0) <= 1e-12 * P:
                    beta2, beta1 = 1.0 - E * x, -Bc * x
                    y = ((qq + c * C_c * x ** 3) / beta2 if abs(beta2) >= abs(beta1) else
                         -(x * x - P - a * C_c * x ** 3) / beta1)
                    F1 = C_c * x ** 3
                    G1 = 1.5 * C_c * x * y
                    dF1 = F1 - Q
                    a2 = t20 * f00 + t21 * G + u20 * dF1 + u21 * G1
                    a3 = t30 * f00 + t31 * G + u30 * dF1 + u31 * G1
                    # the cubic stays >= 0: F > 0 and F1 > 0, check its interior minimum
                    positive_ = True
                    qa, qb = a3 / 2, a2
                    disc = qb * qb - 4 * qa * G
                    if qa != 0.0 and disc >= 0.0:
                        sq = math.sqrt(disc)
                        for tau in ((-qb - sq) / (2 * qa), (-qb + sq) / (2 * qa)):
                            if 0.0 < tau < h and F + tau * (G + tau * (a2 / 2 + tau * a3 / 6)) \
                                    < -1e-12 * Q:
                                positive_ = False
                    if positive_:
                        w1, wv1 = tstep(t, h, F, G, a2, a3)
                        du, dv = (du + dv * h + Wu0 * f00 + Wu1 * G + Wu2 * a2 + Wu3 * a3,
                                  dv + Wv0 * f00 + Wv1 * G + Wv2 * a2 + Wv3 * a3)
                        dw, dwv, F, G, s_prev = w1 - w0, wv1, F1, G1, x
                        done = True
        if done:
            if F > rec.fmax:
                rec.fmax = F
            if F < rec.fmin:
                rec.fmin = F
        else:
            st.update(F=F, G=G, du=du, dv=dv, dw=dw, dwv=dwv, r=r_nodes[kstep],
                      dr=dr_nodes[kstep])
            ok = advance(t, h, r1, dr1, 0)
            F, G, du, dv, dw, dwv = st["F"], st["G"], st["du"], st["dv"], st["dw"], st["dwv"]
            if F > 0.0:
                s_prev = (F / C_c) ** (1 / 3)
            rec.note(F, not ok)
        if progress is not None and (kstep + 1) % report == 0:
            progress(kstep + 1)
        kstep += 1
    rec.row(n, (n * h, F, w0 + delta0 + du, w0 + dw, dv, dwv, r_nodes[n]))


def _hermite_max(d0, dd0, d1, dd1, h):
    """Largest value on [0, h] of the cubic Hermite interpolant of (d0, d0') and (d1, d1')."""
    s = np.linspace(0.0, 1.0, 17)
    h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
    h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
    return float(np.max(d0 * h00 + h * dd0 * h10 + d1 * h01 + h * dd1 * h11))
