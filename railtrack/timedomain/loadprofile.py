"""Wheel-load profiles in the co-simulation harness (issue 23 item 3).

A host's vehicle model passes the track a slowly changing static wheel load ``Q(t)`` (a
curve, braking, body pitch). Here it is given as a CSV profile (``time`` s, ``load`` N;
linear between rows, held after the last) and reaches the coupled run exactly, without
touching the coupling: the wheel is a rigid mass, ``M ü = Q(t) − F``, so its motion is
``u = u_F + u_Q`` with ``u_F`` the response to ``Q(0) − F`` (what the coupling computes
for the constant load ``Q(0)``) and ``u_Q`` the free mass under ``Q(t) − Q(0)``,
``M u_Q'' = Q(t) − Q(0)``, ``u_Q(0) = u_Q'(0) = 0`` (closed form for the piecewise-linear
profile). ``u_Q`` enters the contact compression ``δ0 + Δu − Δw + r`` exactly as the
roughness does, so the run is made with the roughness ``r + u_Q`` and the columns are
put back afterwards (``wheel_displacement`` and ``wheel_velocity`` get ``u_Q``, ``u_Q'``;
``roughness`` is the roughness alone). ``u_Q`` grows like ``t²`` (a 70 kN drop over 8 s
moves a 600 kg free mass by kilometres): the compression is a difference of such numbers,
which costs about ``|u_Q| · 1e-16`` m (1e-12 m there) of it.

The track follows the load when its FMU runs the load-following model
(``load_filter_frequency`` > 0, :mod:`railtrack.statespace.scheduled`); with 0 it stays
linearised about ``Q(0)`` (today's model) and the comparison with the static curve shows
how far that is off.
"""
import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConvergenceError, ParameterError, require
from .cosim import Run, _rate_of, simulate, top_frequency
from .cosim_wheels import MultiRun

__all__ = ["LoadProfile", "read_load_profile", "load_profile", "wheel_load_motion",
           "ProfileRoughness", "ProfileRun", "simulate_with_profile", "MultiProfileRun",
           "simulate_wheels_with_profile", "static_curve_deviation",
           "static_curve_deviation_wheels",
           "zero_phase_low_pass"]


@dataclass(frozen=True)
class LoadProfile:
    """Static wheel load along the run: linear between the rows, held after the last."""

    time: np.ndarray
    """Times, s, shape (m,), increasing, the first 0."""
    load: np.ndarray
    """Loads, N, shape (m, N): one column per wheel."""
    source: str = ""
    """Where it came from (the CSV path)."""

    @property
    def n_wheels(self):
        return int(self.load.shape[1])

    def at(self, t, wheel=0):
        """``Q(t)`` (N) of ``wheel`` at times ``t`` (s), vectorised."""
        return np.interp(np.asarray(t, dtype=float), self.time, self.load[:, wheel])

    def mean(self, duration, wheel=0, start=0.0):
        """Time average of ``Q`` over ``[start, duration]`` (s; N): the load of the
        frequency domain the run is compared with (exact for the piecewise-linear
        profile)."""
        inside = (self.time > start) & (self.time < duration)
        t = np.union1d(self.time[inside], [start, duration])
        q = self.at(t, wheel)
        span = duration - start
        return float(np.trapezoid(q, t) / span) if span > 0 else float(q[0])


def load_profile(time, load, source=""):
    """A checked :class:`LoadProfile` from arrays (``load`` (m,) or (m, N))."""
    t = np.asarray(time, dtype=float).reshape(-1)
    q = np.asarray(load, dtype=float)
    q = q.reshape(t.size, -1) if q.size == t.size * max(q.size // max(t.size, 1), 1) else q
    where = f" in {source}" if source else ""
    if t.size < 1 or q.shape[0] != t.size:
        raise ParameterError(f"--load-profile{where}: needs rows of time and one load per wheel")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise ParameterError(f"--load-profile{where}: times and loads must be finite numbers")
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise ParameterError(f"--load-profile{where}: time must start at 0 s and increase "
                             f"strictly (got {t[0]:g} s first)")
    if np.any(q <= 0):
        raise ParameterError(f"--load-profile{where}: loads must be > 0 N (got "
                             f"{q.min():g} N)")
    return LoadProfile(t, q, source)


def read_load_profile(path, n_wheels=1):
    """Read a CSV profile: header ``time,load`` (one wheel; with ``n_wheels`` > 1 the same
    load on every wheel) or ``time,load_1,...,load_N`` (one column per wheel), then rows in
    s and N. :class:`ParameterError` naming the file and the problem otherwise (a number
    of load columns other than 1 or ``n_wheels`` among them)."""
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"--load-profile {path}: cannot read it ({exc})") from None
    want = ["time", "load"] if n_wheels == 1 else ["time"] + [f"load_{j}" for j in
                                                            range(1, n_wheels + 1)]
    head = [c.strip() for c in rows[0]] if rows else []
    if n_wheels > 1 and head == ["time", "load"]:  # one load for every wheel
        want = head
    elif n_wheels > 1 and head[:1] == ["time"] and head[1:] == [
            f"load_{j}" for j in range(1, len(head))] and len(head) != n_wheels + 1:
        raise ParameterError(f"--load-profile {path}: {len(head) - 1} load columns for "
                             f"{n_wheels} wheels; give 1 (time,load: every wheel) or "
                             f"{n_wheels} ({','.join(want)})")
    if head != want:
        raise ParameterError(f"--load-profile {path}: the header must be {','.join(want)} "
                             f"(time in s, load in N{', one column per wheel' if n_wheels > 1 else ''})")
    try:
        data = np.array([[float(c) for c in r] for r in rows[1:]], dtype=float)
    except ValueError:
        raise ParameterError(f"--load-profile {path}: every value must be a number") from None
    if data.ndim != 2 or data.shape[1] != len(want):
        raise ParameterError(f"--load-profile {path}: every row needs {len(want)} values")
    loads = data[:, 1:] if data.shape[1] - 1 == n_wheels else np.repeat(data[:, 1:],
                                                                         n_wheels, axis=1)
    return load_profile(data[:, 0], loads, str(path))


def wheel_load_motion(profile, mass, t, wheel=0):
    """``(u_Q, u_Q')`` (m, m/s) at times ``t``: the free mass ``mass`` (kg) under
    ``Q(t) − Q(0)`` from rest, exact for the piecewise-linear profile (vectorised)."""
    t = np.asarray(t, dtype=float)
    tk = profile.time
    q = profile.load[:, wheel] - profile.load[0, wheel]
    slope = np.append(np.diff(q) / np.diff(tk), 0.0) if tk.size > 1 else np.zeros(1)
    dt = np.diff(tk)
    # velocity and displacement at the knots (times M)
    v = np.concatenate([[0.0], np.cumsum(q[:-1] * dt + slope[:-1] * dt ** 2 / 2)])
    u = np.zeros(tk.size)
    for i in range(tk.size - 1):  # knots only: a few, not the run's steps
        u[i + 1] = u[i] + v[i] * dt[i] + q[i] * dt[i] ** 2 / 2 + slope[i] * dt[i] ** 3 / 6
    i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, tk.size - 1)
    tau = t - tk[i]
    vel = v[i] + q[i] * tau + slope[i] * tau ** 2 / 2
    disp = u[i] + v[i] * tau + q[i] * tau ** 2 / 2 + slope[i] * tau ** 3 / 6
    return disp / mass, vel / mass


@dataclass
class ProfileRoughness:
    """The roughness ``r`` seen by a run under a load profile: ``r + u_Q`` (m) and its rate
    (the harness's ``sample`` / ``rate`` interface); ``ramp`` fades ``r`` alone in."""

    roughness: object
    profile: LoadProfile
    mass: float
    ramp: float = 0.0
    top_frequency: float = field(init=False)

    def __post_init__(self):
        self.top_frequency = top_frequency(self.roughness)
        self._rate = _rate_of(self.roughness)

    def _fade(self, t):
        if self.ramp <= 0:
            return np.ones_like(t), np.zeros_like(t)
        inside = t < self.ramp
        return (np.where(inside, 0.5 * (1 - np.cos(np.pi * t / self.ramp)), 1.0),
                np.where(inside, 0.5 * np.pi / self.ramp * np.sin(np.pi * t / self.ramp), 0.0))

    def base(self, t):
        """``(r, r')`` of the roughness alone, faded in."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w, dw = self._fade(t)
        r = self.roughness.sample(t)
        return r * w, self._rate(t) * w + r * dw

    def sample(self, t):
        return self.base(t)[0] + wheel_load_motion(self.profile, self.mass, t)[0]

    def rate(self, t):
        return self.base(t)[1] + wheel_load_motion(self.profile, self.mass, t)[1]


@dataclass
class ProfileRun(Run):
    """A :class:`~railtrack.timedomain.cosim.Run` under a load profile: one more column,
    ``wheel_load`` (N), the profile's load at each row."""

    wheel_load: np.ndarray = None

    def columns(self):
        return {**super().columns(), "wheel_load": self.wheel_load}


def simulate_with_profile(track, params, roughness, profile, duration, step=None, ramp=0.0,
                          **kwargs):
    """:func:`railtrack.timedomain.cosim.simulate` with the static wheel load following
    ``profile`` (one wheel). ``track`` starts in equilibrium under ``Q(0)``; ``kwargs`` as
    for ``simulate`` (not ``load``: it is the profile's). Returns a :class:`ProfileRun`
    whose meta adds ``load_profile`` (source, range, mean over the run)."""
    require(profile.n_wheels == 1, f"--load-profile with {profile.n_wheels} load columns: "
            "this run has one wheel (time,load)")
    require("load" not in kwargs, "simulate_with_profile: the load is the profile's")
    M = params.wheel_mass
    Q0 = float(profile.load[0, 0])
    wrapped = ProfileRoughness(roughness, profile, M, ramp)
    run = simulate(track, params, wrapped, duration, step, load=Q0, ramp=0.0, **kwargs)
    uq, vq = wheel_load_motion(profile, M, run.time)
    meta = dict(run.meta)
    meta["ramp"] = ramp
    meta["load_profile"] = {
        "source": profile.source, "load_min": float(profile.load.min()),
        "load_max": float(profile.load.max()), "load_start": Q0,
        "mean_load": profile.mean(run.meta["duration"]),
        "note": "static wheel load Q(t) of the profile (linear between rows); static_load "
                "is its start value"}
    return ProfileRun(run.time, run.contact_force, run.wheel_displacement + uq,
                      run.rail_displacement, run.wheel_velocity + vq, run.rail_velocity,
                      wrapped.base(run.time)[0], run.contact_lost, run.wall_time, meta,
                      wheel_load=profile.at(run.time))


def static_curve_error(run, w0_of, settle=0.0):
    """Largest ``|w(t) / w0(Q(t)) − 1|`` over the rows after ``settle`` s: the run's rail
    displacement against the static curve ``w0_of(Q)`` (m, vectorised) along the profile."""
    keep = run.time >= settle
    ref = w0_of(run.wheel_load[keep])
    return float(np.max(np.abs(run.rail_displacement[keep] / ref - 1))) if keep.any() \
        else math.nan


REFERENCE_FILTER = 2.0  # Hz: the library's load filter, the reference's when the run has none
SETTLED = 9.24  # wc t: the critically damped filter's step response within 1e-3, (1 + x) e^-x


def zero_phase_low_pass(x, h, f_c, ends="odd"):
    """Samples ``x`` (step ``h`` s) forward and backward through the critically damped
    ``wc² / (s + wc)²``, ``wc = 2π f_c`` (Hz; first-order hold): the slow part of ``x``
    without the filter's lag (magnitude ``|H|²``: 1e-4 at ten times ``f_c``). ``ends="odd"``:
    the ends are continued by odd reflection over the filter's settling time, which carries
    a trend on; ``"line"``: by the least-squares line through the settling time's samples
    at that end, for a series with fast content at its ends (odd reflection about a last
    contact force 11.6 kN below the slow part took the slow part from 40 to 34.6 kN 0.1 s
    before the end, where the equilibrium solver then failed; a settling time inside the
    two agree)."""
    from scipy.signal import cont2discrete, filtfilt
    wc = 2 * math.pi * f_c
    b, a, _ = cont2discrete(([wc * wc], [1.0, 2 * wc, wc * wc]), h, method="foh")
    x = np.asarray(x, dtype=float)
    m = int(SETTLED / (wc * h)) + 1
    if ends == "line" and x.size >= 4:
        k = min(m, x.size)
        i = np.arange(k)
        head = np.polyval(np.polyfit(i, x[:k], 1), np.arange(-m, 0))
        tail = np.polyval(np.polyfit(i, x[-k:], 1), np.arange(k, k + m))
        y = np.concatenate([head, x, tail])
        return filtfilt(np.ravel(b), a, y, padlen=min(y.size - 1, m))[m:m + x.size]
    require(ends in ("odd", "line"), f"ends must be odd or line, got {ends!r}")
    return filtfilt(np.ravel(b), a, x, padlen=min(x.size - 1, m))


def _slow_setup(run, f_c, settle):
    """``(f_ref, t, h, edge, t_from, t_to, keep)`` of a static-curve comparison: the filter
    frequency (Hz; :data:`REFERENCE_FILTER` when the run has none), the rows (s, at a
    constant step ``h``), the filter's settling time ``edge`` (s) and the settled rows."""
    f_ref = float(f_c) if f_c else REFERENCE_FILTER
    t = run.time
    h = float(t[1] - t[0])
    require(np.allclose(np.diff(t), h, rtol=1e-9, atol=0.0),
            "static_curve_deviation: needs rows at a constant step")
    edge = SETTLED / (2 * math.pi * f_ref)  # the filter's settling time at either end
    t_from, t_to = max(float(settle), float(t[0]) + edge), float(t[-1]) - edge
    return f_ref, t, h, edge, t_from, t_to, (t >= t_from) & (t <= t_to)


def _too_short(f_ref, edge, t_from, t_to):
    """The static curve of a run too short for the filter: said in the output, not refused
    (the bands are still compared)."""
    return {"max_relative_deviation": None, "from_time": t_from, "to_time": t_to,
            "filter_frequency": f_ref,
            "note": f"not computed: the run is too short, the {f_ref:g} Hz filter settles "
                    f"in {edge:.3g} s from either end (and after --settle); lengthen "
                    "--window"}


def _filter_words(f_ref, f_c, t_from, t_to, edge):
    return (f"the critically damped filter wc²/(s+wc)² at {f_ref:g} Hz ("
            + ("the FMU's load_filter_frequency" if f_c else "the library's choice; the "
               "run's model has no load filter")
            + f"), relative to w0(F̄), largest over t = {t_from:.4g} to {t_to:.4g} s (the "
            f"filter settled: {edge:.3g} s from either end, and after --settle)")


def static_curve_deviation(run, params, pad, f_c, settle, n_loads=120):
    """The rail level of a run under a load profile against ``equilibrium --load`` along
    it. The slow parts of the contact force (``F̄``, the quasi-static load: the profile's
    ``Q(t)`` up to the wheel's inertia) and of ``d = w − w0(F̄)`` are taken by
    :func:`zero_phase_low_pass` at ``f_c`` Hz (the FMU's ``load_filter_frequency``;
    :data:`REFERENCE_FILTER` when the run has none), which takes out the roughness' dynamic
    response (≥ 20 Hz: 1e-2 at 2 Hz) without delaying the slow part; returned: the largest
    ``|d̄ / w0(F̄)|`` after ``settle`` s and away from either end by the filter's settling
    time ``9.24 / wc`` (the filtered ends are not settled). ``w0`` is
    :func:`railtrack.track.equilibrium.equilibrium_of` at ``n_loads`` loads spanning ``F̄``,
    monotone cubic between them. A JSON-ready dict that says what it was computed with."""
    from scipy.interpolate import PchipInterpolator
    from ..track.equilibrium import equilibrium_of
    f_ref, t, h, edge, t_from, t_to, keep = _slow_setup(run, f_c, settle)
    fbar = zero_phase_low_pass(run.contact_force, h, f_ref, "line")
    lo, hi = float(fbar.min()), float(fbar.max())
    if hi - lo < 1e-6 * hi:
        w0 = np.full_like(fbar, equilibrium_of(params, pad, 0.5 * (lo + hi)).w0)
    else:
        grid = np.linspace(lo, hi, n_loads)
        w0 = PchipInterpolator(grid, [equilibrium_of(params, pad, F).w0 for F in grid])(fbar)
    # w filtered once, as F̄ is (see static_curve_deviation_wheels)
    level = zero_phase_low_pass(run.rail_displacement, h, f_ref, "line") - w0
    if not keep.any():
        return _too_short(f_ref, edge, t_from, t_to)
    rel = np.abs(level[keep] / w0[keep])
    k = int(np.argmax(rel))
    return {"max_relative_deviation": float(rel[k]), "at_time": float(t[keep][k]),
            "load_at_it": float(fbar[keep][k]), "from_time": t_from, "to_time": t_to,
            "filter_frequency": f_ref,
            "computed_with": (
                "rail_displacement w(t) against the equilibrium w0 at the quasi-static load "
                "F̄ (the contact force's slow part, the profile's load up to the wheel's "
                "inertia): F̄ and w low-passed forward and backward (no lag; the ends "
                "continued by the least-squares line over the settling time) through "
                + _filter_words(f_ref, f_c, t_from, t_to, edge)
                + f"; w0 from railtrack.track.equilibrium at {n_loads} loads over {lo:.6g} to "
                f"{hi:.6g} N, monotone cubic between them")}


NODES_PER_PERIOD = 25  # equilibrium solves per period of the filter frequency (2 Hz: 20 ms)
MAX_NODES = 600


def static_curve_deviation_wheels(run, params, pad, f_c, settle):
    """:func:`static_curve_deviation` for several wheels (a
    :class:`~railtrack.timedomain.cosim_wheels.MultiRun` under a load profile): each wheel's
    rail level against the static equilibrium of the nonlinear rail under all the wheels'
    quasi-static loads ``F̄_j`` at once
    (:func:`railtrack.frequency.multiwheel.solve_bogie_equilibrium`: unequal loads, every
    wheel's zones and their coupling through the rail). ``F̄_j`` moves with the
    profile, not with a load grid, so the equilibrium is solved at
    :data:`NODES_PER_PERIOD` instants per period of the filter frequency (at most
    :data:`MAX_NODES`; ``F̄`` passes 4e-5 of its content beyond their Nyquist rate) and
    ``w0_j`` is monotone cubic in time between them. Returns the worst wheel's
    ``max_relative_deviation`` (with ``wheel``, ``at_time``, ``loads_at_it``) and
    ``wheels``: per wheel ``max_relative_deviation``, ``at_time``, ``load_at_it``,
    ``loads_at_it`` (every wheel's ``F̄`` then), N."""
    from scipy.interpolate import PchipInterpolator
    from ..frequency.multiwheel import solve_bogie_equilibrium
    f_ref, t, h, edge, t_from, t_to, keep = _slow_setup(run, f_c, settle)
    positions = np.asarray(run.meta["positions"], dtype=float)
    N = positions.size
    fbar = np.column_stack([zero_phase_low_pass(run.contact_force[:, j], h, f_ref, "line")
                            for j in range(N)])
    variant = params.variant(pad)
    law = variant.law

    def w0_at(loads):  # None where the solver cannot resolve the zones (a layout change)
        try:
            return solve_bogie_equilibrium(law, params.EI, positions, loads,
                                           w_limit=variant.w_limit).w0
        except ConvergenceError:
            return None
    still = np.ptp(fbar, axis=0).max() < 1e-6 * fbar.max()
    n = 1 if still else int(min(MAX_NODES, max(2, math.ceil(
        (t[-1] - t[0]) * NODES_PER_PERIOD * f_ref) + 1)))
    tn = np.linspace(t[0], t[-1], n) if not still else t[:1]
    solved = [w0_at([np.interp(tk, t, fbar[:, j]) for j in range(N)]) if not still else
              w0_at(fbar.mean(axis=0)) for tk in tn]
    ok = np.array([w is not None for w in solved])
    dropped = int((~ok).sum())
    if still and ok.all():
        w0 = np.tile(solved[0], (t.size, 1))
    elif ok.sum() >= 2:
        w0 = PchipInterpolator(tn[ok], np.array([w for w in solved if w is not None]),
                               axis=0)(t)
    else:
        return {"max_relative_deviation": None, "wheels": None, "filter_frequency": f_ref,
                "note": "not computed: the equilibrium under the wheels' loads did not "
                        "converge (a zone layout change of the rail under them)"}
    # w filtered once, as F̄ is (w - w0(F̄) filtered would filter w0's load twice: F̄'s slow
    # wiggles, ±250 N under 2 Hz, moved it by 4e-3)
    level = np.column_stack([zero_phase_low_pass(run.rail_displacement[:, j], h, f_ref,
                                                 "line") for j in range(N)]) - w0
    if not keep.any():
        return {**_too_short(f_ref, edge, t_from, t_to), "wheels": None}
    rel = np.abs(level[keep] / w0[keep])  # (rows kept, N)
    tk, fk = t[keep], fbar[keep]
    wheels = []
    for j in range(N):
        k = int(np.argmax(rel[:, j]))
        wheels.append({"wheel": j + 1, "max_relative_deviation": float(rel[k, j]),
                       "at_time": float(tk[k]), "load_at_it": float(fk[k, j]),
                       "loads_at_it": fk[k].tolist()})
    worst = max(wheels, key=lambda w: w["max_relative_deviation"])
    return {"max_relative_deviation": worst["max_relative_deviation"],
            "wheel": worst["wheel"], "at_time": worst["at_time"],
            "loads_at_it": worst["loads_at_it"], "from_time": t_from, "to_time": t_to,
            "filter_frequency": f_ref, "wheels": wheels,
            "computed_with": (
                "each wheel's rail_displacement_J against the static equilibrium of the "
                "nonlinear rail under every wheel's quasi-static load F̄_J at once (the "
                "contact forces' slow parts, each the wheel's profile load up to its "
                "inertia): F̄_J and w_J low-passed forward and backward (no lag; the ends "
                "continued by the least-squares line over the settling time) through "
                + _filter_words(f_ref, f_c, t_from, t_to, edge)
                + f"; w0_J from railtrack.frequency.multiwheel.solve_bogie_equilibrium "
                f"(unequal loads) at {n} instants"
                + ("" if still else f" {(t[-1] - t[0]) / (n - 1):.3g} s apart, monotone "
                   "cubic in time between them")
                + (f" ({dropped} of them left out: the solver did not converge there, at a "
                   "zone layout change)" if dropped else "")),
            "equilibrium_nodes_left_out": dropped}


class MultiProfileRun(MultiRun):
    """A :class:`~railtrack.timedomain.cosim_wheels.MultiRun` under a load profile: one
    more column per wheel, ``wheel_load_J`` (N), the profile's load of wheel J."""

    def __init__(self, *args, wheel_load=None):
        super().__init__(*args)
        self.wheel_load = wheel_load

    def columns(self):
        out = super().columns()
        for j in range(self.wheel_load.shape[1]):
            out[f"wheel_load_{j + 1}"] = self.wheel_load[:, j]
        return out


def simulate_wheels_with_profile(track, params, roughness, profile, duration, step, speed,
                                 ramp=0.0, **kwargs):
    """:func:`railtrack.timedomain.cosim_wheels.simulate_wheels` with each wheel's static
    load following its column of ``profile``, as :func:`simulate_with_profile` per wheel:
    the run is made at the start loads (``track`` started with ``static_load[j] = Q_j(0)``)
    with each free mass's motion under ``Q_j(t) − Q_j(0)`` added to the roughness wheel j
    meets (undelayed: the load is the wheel's, not the rail's), and the columns put back.
    Returns a :class:`MultiProfileRun`; meta adds ``load_profile`` (per-wheel lists)."""
    from .cosim_wheels import _delayed_roughness, simulate_wheels
    N = track.n_ports
    require(profile.n_wheels == N, f"--load-profile with {profile.n_wheels} load columns: "
            f"this run has {N} wheels")
    M = params.wheel_mass

    def motion(t):
        u, du = zip(*(wheel_load_motion(profile, M, t, j) for j in range(N)))
        return np.column_stack(u), np.column_stack(du)
    run = simulate_wheels(track, params, roughness, duration, step, speed, ramp=ramp,
                          loads=profile.load[0], motion=motion, **kwargs)
    uq, vq = motion(run.time)
    meta = dict(run.meta)
    dur = run.meta["duration"]
    meta["load_profile"] = {
        "source": profile.source, "load_min": profile.load.min(axis=0).tolist(),
        "load_max": profile.load.max(axis=0).tolist(),
        "load_start": profile.load[0].tolist(),
        "mean_load": [profile.mean(dur, j) for j in range(N)],
        "note": "static load Q_j(t) of wheel j (lists: wheel 1 first; linear between rows): "
                "static_load[j] is its start value, wheel_static_loads in this sidecar"}
    rough = _delayed_roughness(roughness, ramp, track.positions, speed)(run.time)[0]
    return MultiProfileRun(run.time, run.contact_force, run.wheel_displacement + uq,
                           run.rail_displacement, run.wheel_velocity + vq, run.rail_velocity,
                           rough, run.contact_lost, run.wall_time, meta,
                           wheel_load=np.column_stack([profile.at(run.time, j)
                                                       for j in range(N)]))
