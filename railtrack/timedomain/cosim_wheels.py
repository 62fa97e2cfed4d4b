"""Several wheels on one rail in the time domain: N rigid wheels, each with its Hertz
contact, on an N-port track FMU (``contact_force[j]``, ``rail_displacement[j]``, ...).

Wheel j sits at ``x_j`` (wheel 1 at 0 leads, the train runs towards +x) and meets the
one rail roughness at ``x_j + V t``: ``r_j(t) = r(t + x_j / V)`` with ``r(t)`` the
roughness wheel 1 meets.

The coupling is :mod:`railtrack.timedomain.cosim`'s implicit cubic Hermite scheme for N ports: over
each step every contact force is the cubic Hermite polynomial of its end values and
rates, sent to the FMU as Taylor cubics (exact track response); each wheel
``M ü_j = Q − F_j`` is integrated exactly. The end compressions and rates are affine in
the 2N unknowns ``(F1_j, Ḟ1_j)``; that map comes through FMI only: the sensitivities
(2N × 4N) of the end rail displacements and velocities to each port's Taylor
coefficients are identified once per step size (steps from the equilibrium state, the
state restored with FMU get/set state), and each step's free response (every port's
start force held) is probed and rolled back before the step is taken. The Hertz laws at the
step end, ``F1_j = C_c δ_j^{3/2}``, ``Ḟ1_j = (3/2) C_c δ_j^{1/2} δ̇_j``, are solved by
Newton's method in the 2N unknowns.

Loss of contact is handled per wheel with an active set (a wheel whose end compression
would be ≤ 0 gets zero force at the step end; a wheel in free flight whose compression at
the end is > 0 is back in contact), without the step halving of the single-wheel scheme:
the instant of loss or recontact is resolved to one step only (``contact_lost_J`` flags
the steps).
"""
import math
import time

import numpy as np

from . import stepmap
from .cosim import Run, _hermite_maps, _ramped, run_grid, top_frequency
from ..errors import ParameterError, RailtrackError, positive, require
from .excitation import Harmonics, Profile
from ..statespace.fits import load_bogie_fit
from ..track.hertz import contact_stiffness
from ..statespace.mimo import MatrixStateSpace

__all__ = ["MultiRun", "check_step_wheels", "simulate_wheels", "wheel_roughness"]


class MultiRun(Run):
    """:class:`railtrack.timedomain.cosim.Run` with arrays of shape (rows, N), one column per wheel."""

    def columns(self):
        """CSV columns: ``time`` then ``contact_force_J``, ``wheel_displacement_J``,
        ``rail_displacement_J``, ``roughness_J``, ``contact_lost_J`` per wheel J = 1..N,
        then the velocities."""
        out = {"time": self.time}
        N = self.contact_force.shape[1]
        for name in ("contact_force", "wheel_displacement", "rail_displacement", "roughness",
                     "contact_lost", "wheel_velocity", "rail_velocity"):
            for j in range(N):
                out[f"{name}_{j + 1}"] = getattr(self, name)[:, j]
        return out


def wheel_roughness(rough_at, positions, speed):
    """``t -> (r, r')`` arrays (len(t), N): the roughness each wheel meets (delays x_j/V)."""
    shifts = np.asarray(positions, dtype=float) / speed

    def at(t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        rs, drs = zip(*(rough_at(t + d) for d in shifts))
        return np.column_stack(rs), np.column_stack(drs)
    return at


def _delayed_roughness(roughness, ramp, positions, speed):
    """:func:`wheel_roughness` of the ramped ``roughness``, each wheel's delay folded into
    the roughness itself (:func:`railtrack.timedomain.excitation._ramped`): random roughness
    stays one inverse FFT per wheel."""
    ats = [_ramped(roughness, ramp, x / speed) for x in np.asarray(positions, dtype=float)]

    def at(t):
        rs, drs = zip(*(a(t) for a in ats))
        return np.column_stack(rs), np.column_stack(drs)
    return at


def _with_motion(rough, motion):
    """``rough`` (``t -> (r, r')`` per wheel) plus ``motion`` (the same shape)."""
    def at(t):
        (r, dr), (u, du) = rough(t), motion(np.atleast_1d(np.asarray(t, dtype=float)))
        return r + u, dr + du
    return at


def _fit_model(params, positions):
    doc = load_bogie_fit(params, positions)
    return MatrixStateSpace(np.array(doc["A"]), np.array(doc["B"]), np.array(doc["C"]))


def check_step_wheels(params, positions, roughness, step, speed, tolerance=0.01):
    """:func:`railtrack.timedomain.cosim.check_step` for N wheels (hermite scheme): Nyquist,
    stability of the linearised N-wheel step map, the step chosen when ``None``."""
    from ..statespace.fitcache import one_blas_thread
    with one_blas_thread():  # dense linear algebra of order ~200: threads cost more
        return _check_step_wheels(params, positions, roughness, step, speed, tolerance)


def _check_step_wheels(params, positions, roughness, step, speed, tolerance):
    tolerance = positive("--tolerance", tolerance)
    f_top = top_frequency(roughness)
    ss = _fit_model(params, positions)
    M, k = params.wheel_mass, float(contact_stiffness(params.contact_constant, params.load))
    chosen = step is None
    if chosen:
        require(f_top is not None, "--step is needed for this roughness (no top frequency)")
        broadband = isinstance(roughness, Profile) or (isinstance(roughness, Harmonics)
                                                         and roughness.f.size > 1)
        step = stepmap.bogie_largest_step(ss, M, k, f_top, positions, speed, tolerance,
                                          f_low=20.0 if broadband else None)
    h = positive("--step", step, "s")
    if f_top is not None and f_top >= 0.5 / h:
        raise ParameterError(f"the roughness reaches {f_top:.6g} Hz, at or above the Nyquist "
                             f"frequency {0.5 / h:.6g} Hz of --step {h:g} s; use --step < "
                             f"{0.5 / f_top:.3g} s")
    rho = stepmap.bogie_spectral_radius(ss, M, k, h)
    if rho >= 1:
        raise ParameterError(f"--step {h:g} s is unstable for several wheels (spectral radius "
                             f"{rho:.4g} of the linearised N-wheel step map); use a smaller "
                             "--step")
    err = (float(stepmap.bogie_step_error(ss, M, k, h, [f_top], positions, speed)[0])
           if f_top is not None else None)
    return h, {"spectral_radius": rho, "top_frequency": f_top, "predicted_error": err,
               "step_chosen": chosen, "tolerance": tolerance}


def _identify(track, h, Q, w0):
    """Sensitivities (2N, 4N) of the end rail displacements and velocities to the Taylor
    coefficients (column i N + k: coefficient i of port k), through the FMU; ``Q`` (N,)
    the ports' static loads."""
    N = track.n_ports
    track.checkpoint()
    S = np.empty((2 * N, 4 * N))
    for i in range(4):
        for k in range(N):
            scale = float(np.mean(Q)) / h ** i * math.factorial(i)
            for _ in range(2):  # second pass rescaled so the response is far above rounding
                track.to_equilibrium()
                U = np.zeros((4, N))
                U[0] = Q
                U[i, k] += scale
                w, wv = track.step_ports(0.0, h, U)
                dw = w - w0
                if abs(dw[k]) >= 1e-4:
                    break
                scale *= 1e-3 / max(abs(dw[k]), 1e-300)
            S[:N, i * N + k], S[N:, i * N + k] = dw / scale, wv / scale
    track.rollback()
    return S


class _Maps:
    """Per-step-size affine maps: ``(δ, δ̇)`` at the end = ``base + L0 f0 + L1 f1`` with
    ``f = (ΔF, Ḟ)`` of all wheels (2N), ``base`` from the free response; wheel motion
    ``Δu += u' h + Wu a``, ``u' += Wv a`` for the Taylor coefficients ``a`` (4, N)."""

    def __init__(self, S, h, M, N):
        T0, T1 = _hermite_maps(h)
        inv = -1.0 / M
        self.Wu = inv * np.array([h ** 2 / 2, h ** 3 / 6, h ** 4 / 24, h ** 5 / 120])
        self.Wv = inv * np.array([h, h ** 2 / 2, h ** 3 / 6, h ** 4 / 24])
        self.T0, self.T1, self.h = T0, T1, h

        def lin(T):
            out = np.empty((2 * N, 2 * N))
            for c in range(2 * N):  # unit f: ΔF of wheel c (c < N) or Ḟ of wheel c - N
                f = np.zeros((2, N))
                f[c // N, c % N] = 1.0
                a = T @ f  # (4, N)
                rail = S @ a.ravel()
                out[:N, c] = self.Wu @ a - rail[:N]
                out[N:, c] = self.Wv @ a - rail[N:]
            return out
        # the free response holds the start forces (schemes._HermiteStep): the rail's part
        # of a constant ΔF0 is in it
        self.L0, self.L1 = lin(T0), lin(T1)
        self.L0[:, :N] += S[:, :N]

    def taylor(self, f0, f1):
        return self.T0 @ f0 + self.T1 @ f1


def _solve_end(mp, pq, Q, C_c, guess, active):
    """End forces and rates (2, N) of the active wheels (Newton in 2N unknowns)."""
    N = guess.shape[1]
    y = guess.copy()
    y[:, ~active] = 0.0
    idx = np.concatenate([active, active])
    for _ in range(60):
        f1 = np.vstack([y[0] - Q, y[1]])
        z = pq + mp.L1 @ f1.ravel()
        d, dd = z[:N], z[N:]
        ds = np.sqrt(np.maximum(d, 0.0))
        R = np.concatenate([y[0] - C_c * ds ** 3, y[1] - 1.5 * C_c * ds * dd])
        J = np.eye(2 * N)
        g = np.zeros((2 * N, 2 * N))  # ∂(law)/∂(δ, δ̇)
        g[np.arange(N), np.arange(N)] = 1.5 * C_c * ds
        with np.errstate(over="ignore"):  # δ → 0 while active: ∞, Newton fails and the
            # caller reports the known limit (a wheel leaving the rail), not a warning
            g[N + np.arange(N), np.arange(N)] = 0.75 * C_c * dd / np.maximum(ds, 1e-300)
        g[N + np.arange(N), N + np.arange(N)] = 1.5 * C_c * ds
        J = J - g @ mp.L1
        R, J = R[idx], J[np.ix_(idx, idx)]
        step = np.linalg.solve(J, R)
        flat = y.ravel()
        flat[idx] -= step
        y = flat.reshape(2, N)
        if np.all(np.abs(step) <= 1e-11 * (np.max(Q) + np.abs(y.ravel()[idx]))):  # rounding
            break
    else:
        raise RailtrackError(f"the implicit contact solve of several wheels did not converge (last step {step}, y {y})")
    f1 = np.vstack([y[0] - Q, y[1]])
    z = pq + mp.L1 @ f1.ravel()
    return y, z[:N]


def simulate_wheels(track, params, roughness, duration, step, speed, progress=None, ramp=0.0,
                    output_interval=None, tolerance=0.01, guard=True, master="auto",
                    loads=None, motion=None):
    """Couple N wheels to the N-port ``track`` (:class:`railtrack.timedomain.cosim.TrackFMU` of a
    multi-port FMU); arguments as :func:`railtrack.timedomain.cosim.simulate`, ``speed`` m/s (the
    roughness delays between the wheels). Returns a :class:`MultiRun`.

    ``loads`` (N, shape (N,)): the wheels' static loads, default the parameter set's; the
    track must have been started at them (``static_load[j]``, :class:`TrackFMU`'s
    ``wheel_loads``), else refused. ``motion``: ``t -> (u, u')`` (m, m/s; arrays (len(t), N)) added
    to each wheel's roughness, undelayed (the free masses under a load profile,
    :func:`railtrack.timedomain.loadprofile.simulate_wheels_with_profile`).

    ``master="auto"``: the steps in which every wheel stays on the rail in compiled code
    (:func:`railtrack.timedomain.compiled.wheels_master`) where it can be built and the
    track is a native FMU; ``"python"``: all in Python (the reference). ``meta["master"]``
    says which ran."""
    duration = positive("--duration", duration, "s")
    require(getattr(track, "n_ports", 1) >= 2, "several wheels need a multi-port track FMU "
            "('railtrack build-fmu --wheels N --spacing S')")
    require(track.cubic and track.stateful, "the multi-port FMU has no contact_force_rate "
            "inputs or no FMU state")
    positions = track.positions
    N = positions.size
    if guard:
        h, info = check_step_wheels(params, positions, roughness, step, speed, tolerance)
    else:
        h, info = positive("--step", step, "s"), {}
    require(master in ("auto", "python"), f"master must be auto or python, got {master!r}")
    Q = np.full(N, params.load) if loads is None else np.asarray(loads, dtype=float)
    got = np.asarray(getattr(track, "static_loads", np.full(N, track.static_load)))
    if got.shape != Q.shape or np.any(np.abs(got - Q) > 1e-9 * Q):
        raise ParameterError(f"the track was linearised about the wheel loads {got.tolist()} N "
                             f"but the wheels' are {Q.tolist()} N")
    n, every = run_grid(track, params, duration, h, output_interval, load=track.static_load)
    M, C_c = params.wheel_mass, params.contact_constant
    delta0 = (Q / C_c) ** (2 / 3)
    w0 = track.w0_ports
    rough = _delayed_roughness(roughness, ramp, positions, speed)
    if motion is not None:
        rough = _with_motion(rough, motion)
    rows = n // every + 1
    cols = {k: np.empty((rows, N)) for k in ("F", "u", "w", "v", "wv", "r")}
    lost = np.zeros((rows, N), dtype=np.int8)
    lost_since = np.zeros(N, dtype=bool)
    maps = {}
    t_start = time.perf_counter()
    mp = maps[h] = _Maps(_identify(track, h, Q, w0), h, M, N)
    r_nodes, dr_nodes = rough(np.arange(n + 1) * h)
    F, G = Q.copy(), np.zeros(N)
    du, dv, dw, dwv = (np.zeros(N) for _ in range(4))
    fmax, fmin, any_lost = Q.max(), Q.min(), False
    events = []
    report = max(n // 100, 1)
    Qrow = Q.copy()
    Ufree = np.zeros((4, N))  # the free response: row 0, each step's start forces
    fast, note, factory = None, "master='python'", None
    if master == "auto" and np.ptp(Q) > 0:  # the compiled loop has one static load
        note = "per-wheel static loads: the steps in Python"
    elif master == "auto":
        from .compiled import wheels_master
        factory, note = wheels_master(track)
        if factory is not None:
            fast = factory(mp, h, Q[0], C_c, delta0[0], w0, r_nodes, dr_nodes, every,
                           [cols[c] for c in ("F", "u", "w", "v", "wv", "r")], lost)
    k = 0
    while True:
        if fast is not None and k < n:  # steps with every wheel on the rail, compiled
            stop = min(n, (k // report + 1) * report)
            k, (F, G, du, dv, dw, dwv), (fmax, fmin) = fast(
                k, stop, (F, G, du, dv, dw, dwv), (fmax, fmin), lost_since)
            if k == stop:
                if progress is not None and k % report == 0:
                    progress(k)
                if k < n:
                    continue
        if k % every == 0:
            j = k // every
            for key, val in (("F", F), ("u", w0 + delta0 + du), ("w", w0 + dw), ("v", dv),
                             ("wv", dwv), ("r", r_nodes[k])):
                cols[key][j] = val
            lost[j] = lost_since
            lost_since[:] = False
        if k == n:
            break
        t = k * h
        track.checkpoint()
        Ufree[0] = F
        wf, wvf = track.step_ports(t, h, Ufree)
        track.rollback()
        f0 = np.vstack([F - Q, G])
        base = np.concatenate([delta0 + du + dv * h - (wf - w0) + r_nodes[k + 1],
                               dv - wvf + dr_nodes[k + 1]])
        pq = base + mp.L0 @ f0.ravel()
        # active set: open wheels whose compression with zero end force stays <= 0 are out
        active = np.ones(N, dtype=bool)
        guess = np.vstack([np.where(F > 0, F, Q), G])
        for _ in range(N + 1):
            y, d = _solve_end(mp, pq, Q, C_c, guess, active)
            out = active & (d <= 0.0)
            if not out.any():
                break
            active &= ~out
        F1, G1 = y[0], y[1]
        opened = ~active
        if opened.any() or (F <= 0).any():
            any_lost = True
            lost_since |= opened | (F <= 0)
        for j in np.nonzero(opened != (F <= 0))[0]:
            events.append((round(t + h, 12), "loss" if opened[j] else "contact", int(j + 1)))
        a = mp.taylor(f0, np.vstack([F1 - Q, G1]))
        U = a.copy()
        U[0] += Qrow
        w1, wv1 = track.step_ports(t, h, U)
        du, dv = du + dv * h + mp.Wu @ a, dv + mp.Wv @ a
        dw, dwv, F, G = w1 - w0, wv1, np.maximum(F1, 0.0), G1
        fmax, fmin = max(fmax, F.max()), min(fmin, F.min())
        if progress is not None and (k + 1) % report == 0:
            progress(k + 1)
        k += 1
    wall = time.perf_counter() - t_start
    meta = {"steps": n, "step": h, "duration": round(n * h, 12), "scheme": "hermite",
            "ramp": ramp, "output_interval": every * h, "wheel_mass": M, "static_load": track.static_load,
            "wheel_static_loads": Q.tolist(),
            "contact_constant": C_c, "n_wheels": int(N),
            "delta0": float((track.static_load / C_c) ** (2 / 3)),
            "wheel_delta0": delta0.tolist(),
            "positions": positions.tolist(), "static_rail_deflection": w0.tolist(),
            "max_contact_force": fmax, "min_contact_force": fmin, "contact_lost": any_lost,
            "contact_events": events, "contact_force_at": "step end",
            "master": "python" if fast is None else "compiled",
            "compiled_steps": 0 if fast is None else factory.taken[0],
            **({"master_note": note} if fast is None and note else {}),
            **{k: v for k, v in info.items()}}
    return MultiRun(cols["F"][:, 0] * 0 + np.arange(rows) * every * h, cols["F"], cols["u"],
                    cols["w"], cols["v"], cols["wv"], cols["r"], lost, wall, meta)


def _bogie_identity(path):
    """``(parameter digest, positions)`` of a multi-port FMU this project built, else None."""
    import json
    import zipfile
    try:
        with zipfile.ZipFile(path) as z:
            doc = json.loads(z.read("resources/railtrack_fits/bogie.json"))
        return doc["parameter_digest"], [float(x) for x in doc["positions"]]
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        return None


def resolve_bogie_fmu(params, positions, spec="python", progress=None):
    """``--fmu python|native|PATH`` for several wheels → path of a multi-port FMU for
    ``positions`` built from the current fits (``python``, ``native`` (C, FMI 2.0): built
    or rebuilt in ``fmu_build/bogie_<layout>/`` when needed; PATH: used when it is one for the same
    parameters and positions, built there when nothing is at PATH, else refused)."""
    from pathlib import Path

    from ..fmu.build import FMU_NAME, build_fmu, default_out
    from ..fmu.sources import built_from_current_sources
    positions = [float(x) for x in positions]
    from ..fmu.native import NATIVE2_NAME
    spec = "python" if spec is None else str(spec)
    path = (default_out(positions) / FMU_NAME if spec == "python" else
            default_out(positions) / f"{NATIVE2_NAME}.fmu" if spec == "native" else Path(spec))
    ident = _bogie_identity(path) if path.exists() else None
    same = ident is not None and ident[0] == params.digest and np.allclose(
        ident[1], positions, rtol=0, atol=1e-9)
    if same and (spec not in ("python", "native") or built_from_current_sources(path)):
        return path
    # the cache's own FMU of other fits or older model sources is rebuilt below; a user's
    # PATH, or a file in the cache that railtrack did not build, is refused
    if path.exists() and (spec not in ("python", "native") or (spec == "native" and
                                                               ident is None)):
        what = ("a multi-port FMU for other parameters or wheel positions" if ident else
                "not a multi-port FMU built by railtrack")
        raise ParameterError(f"--fmu {path} is {what}; refusing to use or overwrite it "
                             f"(build one with 'railtrack build-fmu --positions "
                             f"{','.join(f'{x:g}' for x in positions)} --out DIR')")
    require(path.suffix == ".fmu", f"--fmu must name a .fmu file, got {path}")
    if progress:
        progress(f"building {path}")
    if spec == "native":
        from ..fmu.build import build_fmus
        return build_fmus(path.parent, params.source, ("native",), positions)["native"]
    built = build_fmu(path.parent, params.source, positions)
    if built != path:
        built.replace(path)
    return path
