"""A wheel rolling over discrete supports in the time domain (docs/model.md, section 12).

The track is a bay FMU (:mod:`railtrack.fmu.bay`: ``RailTrackBay*.fmu``, built from the
bay fits); before every step the harness sets ``wheel_position = x0 + V t`` and
``wheel_speed = V`` with the force, so the track seen at the contact moves through the
bays. On a smooth rail (:class:`NoRoughness`) the only excitation is the track's own
variation: the sleeper-passing frequency ``V/d`` and its harmonics (parametric
excitation). The coupling itself is the one of :func:`railtrack.timedomain.cosim.simulate`;
the hermite scheme's sensitivities of the track to the force cubic depend on the place in
the bay, so they are identified through FMI at :data:`HERMITE_TABLE` positions per bay
(per step size) and interpolated at each step's end position
(:meth:`RollingTrackFMU.hermite_table`; with those of one position only, the passing
lines at 2V/d and 3V/d came out 3.6 % and 12 % high at 160 km/h, h = 1e-4 s, first order
in h).

Guard rails (:func:`rolling_step`), before anything runs:

* the step: chosen (``step=None``) as the largest R10 step for which the frozen track at
  every checked bay position holds ``tolerance`` from 20 Hz to ``f_top`` (2.5 kHz, the
  bay fits' accuracy band);
* the passing harmonics: ``V/d`` at or above the step's Nyquist frequency is refused; the
  useful band of the step (the highest frequency where the frozen-track error stays within
  the tolerance) says how many harmonics ``k V/d`` the run resolves, with a warning when
  not even the first;
* stability with the time-varying track: the Floquet multipliers of the linearised
  coupled step map over one bay, ``Π_k M(ξ_k)`` (the scheme's map with the track frozen at
  each step's end position, rail velocity with the convection term ``(V/d) C'(ξ) q``); a
  multiplier on or outside the unit circle is refused.
"""
import math
import warnings

import numpy as np

from . import stepmap
from ..errors import ParameterError, RailtrackError, positive, require
from ..track.hertz import contact_stiffness
from .cosim import CUBIC_INPUTS, TrackFMU, simulate

__all__ = ["NoRoughness", "F_TOP", "CHECK_POSITIONS", "STATIC_LOAD_NOTE",
           "passing_frequency", "rolling_step",
           "floquet_step_multipliers", "RollingTrackFMU", "simulate_rolling"]

F_TOP = 2500.0
"""Top of the band the rolling run must resolve, Hz (the bay fits' accuracy band)."""
CHECK_POSITIONS = (0.0, 0.125, 0.25, 0.375, 0.5)
"""Bay positions ξ at which the frozen track's step error is checked."""
ROLLING_INPUTS = CUBIC_INPUTS + ("wheel_position", "wheel_speed")
STATIC_LOAD_NOTE = (
    "the static load's deflection under the moving wheel is w0(xi) + delta(xi; V): the "
    "quasi-static w0 and the moving static load delta of the linearised, space-time "
    "periodic track (docs/model.md (12.4)), tabulated 0-300 km/h in the bay FMU and held "
    "at 300 km/h beyond; against a moving-wheel FE track (medium pad, Timoshenko) the "
    "smooth-rail lines are within 0.26 dB at V/d (80, 160 km/h), +0.06 dB at 2V/d at "
    "160 km/h and +1.2 dB at 2V/d at 80 km/h")
"""What the rolling model takes for the static load, in every rolling run's output
(``static_load_model``; the numbers: tests/test_rolling_cross.py)."""
HERMITE_TABLE = 128
"""Bay positions per bay at which the hermite scheme's sensitivities are identified."""


class NoRoughness:
    """A smooth rail: ``r(t) = 0`` (``--roughness none``)."""

    top_frequency = None

    def sample(self, t):
        return np.zeros(np.shape(np.atleast_1d(t)))


def passing_frequency(speed, bay):
    """Sleeper-passing frequency ``V/d`` (Hz) of speed ``speed`` (m/s) over bay ``bay`` (m)."""
    return float(speed) / float(bay)


def _frozen(fits, xi, speed):
    """``(model, rate_extra)`` of the track frozen at ξ, with the convection row
    ``(V/d) dC/dξ`` of the rail velocity."""
    return fits.model(xi), speed / fits.bay * fits.output_row_slope(xi)


def floquet_step_multipliers(fits, wheel_mass, k_contact, speed, h, scheme):
    """Floquet multipliers of the linearised coupled step map over one bay.

    The product ``Π_k M_k`` of the scheme's step maps (:func:`stepmap.step_map`) over the
    ``N = max(1, round(d/(V h)))`` steps of one bay, the track frozen at each step's end
    position ``ξ_k = k V h/d`` with the convection term in the rail velocity. Returns the
    eigenvalues (all inside the unit circle: the rolling run is stable at this step).
    """
    n_steps = max(1, int(round(fits.bay / (speed * h))))
    P = None
    for k in range(1, n_steps + 1):
        xi = (k * speed * h / fits.bay) % 1.0
        model, extra = _frozen(fits, xi, speed)
        M = stepmap.step_map(model, wheel_mass, k_contact, h, scheme, rate_extra=extra)[0]
        P = M if P is None else M @ P
    return np.linalg.eigvals(P)


def _useful_band(fits, wheel_mass, k_contact, h, scheme, tolerance):
    """Highest frequency (Hz, below Nyquist) up to which the frozen track at every
    :data:`CHECK_POSITIONS` holds ``tolerance`` (from 20 Hz)."""
    f = np.geomspace(20.0, 0.499 / h, 160)
    err = np.max([stepmap.step_error(fits.model(x), wheel_mass, k_contact, h, scheme, f)
                  for x in CHECK_POSITIONS], axis=0)
    bad = np.nonzero(err > tolerance)[0]
    return float(f[-1] if bad.size == 0 else (f[bad[0] - 1] if bad[0] > 0 else 0.0))


def rolling_step(fits, params, speed, step=None, scheme="hermite", tolerance=0.01,
                 roughness=None, f_top=F_TOP, load=None):
    """Guard rails of a rolling run (module docstring); choose the step when ``step`` is None.

    Parameters
    ----------
    fits : BayFits
        The bay fits the FMU was built from.
    params : TrackParameters
        Wheel mass and contact constant.
    speed : float
        Wheel speed, m/s (> 0).
    step : float or None
        Communication step, s.
    roughness : object with ``sample``, optional
        Its top frequency (if any) must lie below the step's Nyquist frequency too.
    f_top : float
        Top of the band the chosen step must resolve, Hz.

    Returns
    -------
    (step, info) : info holds ``passing_frequency`` (Hz), ``nyquist`` (Hz),
        ``useful_band`` (Hz), ``passing_harmonics_resolved``, ``floquet_max`` (largest
        multiplier modulus over one bay), ``step_chosen``, ``tolerance``,
        ``spectral_radius`` (the frozen maps' largest), ``top_frequency``,
        ``predicted_error`` (at ``f_top``, worst checked position).
    """
    require(scheme in stepmap.SCHEMES,
            f"--scheme must be one of {', '.join(stepmap.SCHEMES)}, got {scheme!r}")
    speed = positive("--speed", speed, "m/s")
    tolerance = positive("--tolerance", tolerance)
    M = params.wheel_mass
    k_H = float(contact_stiffness(params.contact_constant, params.load if load is None
                                  else load))
    chosen = step is None
    r_top = getattr(roughness, "top_frequency", None) if roughness is not None else None
    if r_top is None and roughness is not None:
        from .cosim import top_frequency
        r_top = top_frequency(roughness)
    top = max(f_top, r_top or 0.0)
    if chosen:
        step = min(stepmap.largest_step(fits.model(x), M, k_H, scheme, top, tolerance,
                                        f_low=20.0) for x in CHECK_POSITIONS)
    h = positive("--step", step, "s")
    f_pass = passing_frequency(speed, fits.bay)
    nyq = 0.5 / h
    if f_pass >= nyq:
        raise ParameterError(f"the sleeper-passing frequency {f_pass:.6g} Hz (V/bay) is at or "
                             f"above the Nyquist frequency {nyq:.6g} Hz of --step {h:g} s; use "
                             f"--step < {0.5 / f_pass:.3g} s")
    if r_top is not None and r_top >= nyq:
        raise ParameterError(f"the roughness reaches {r_top:.6g} Hz, at or above the Nyquist "
                             f"frequency {nyq:.6g} Hz of --step {h:g} s")
    rho = max(stepmap.spectral_radius(fits.model(x), M, k_H, h, scheme) for x in CHECK_POSITIONS)
    mu = float(np.abs(floquet_step_multipliers(fits, M, k_H, speed, h, scheme)).max())
    if rho >= 1 or mu >= 1:
        raise ParameterError(f"--step {h:g} s is unstable with the {scheme} scheme on the "
                             f"rolling track (largest Floquet multiplier over a bay {mu:.6g}, "
                             f"frozen step maps' spectral radius {rho:.6g}); use a smaller "
                             "--step")
    band = _useful_band(fits, M, k_H, h, scheme, tolerance)
    resolved = int(math.floor(band / f_pass)) if f_pass > 0 else 0
    if resolved < 1:
        warnings.warn(f"--step {h:g} s holds --tolerance {tolerance:g} only up to "
                      f"{band:.4g} Hz, below the sleeper-passing frequency {f_pass:.4g} Hz: "
                      "the parametric excitation is not resolved", stacklevel=2)
    err = float(max(stepmap.step_error(fits.model(x), M, k_H, h, scheme, [f_top])[0]
                    for x in CHECK_POSITIONS)) if f_top < nyq else None
    return h, {"passing_frequency": f_pass, "nyquist": nyq, "useful_band": band,
               "passing_harmonics_resolved": resolved, "floquet_max": mu,
               "spectral_radius": rho, "step_chosen": chosen, "tolerance": tolerance,
               "top_frequency": top, "predicted_error": err}


class RollingTrackFMU(TrackFMU):
    """:class:`TrackFMU` of a bay FMU with the wheel moving: every step sets
    ``wheel_position = speed t`` and ``wheel_speed = speed`` (m/s) with the force cubic;
    the wheel starts above a sleeper, at rest in the static equilibrium there."""

    def __init__(self, path, pad="medium", speed=0.0, instance_name="track"):
        from fmpy import read_model_description
        from ..fmu.fmicall import FastFMI2
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        missing = [n for n in ROLLING_INPUTS if n not in vr]
        if missing:
            raise RailtrackError(f"{path} is not a discrete-support FMU (no {missing[0]}); "
                                 "build one with 'railtrack build-fmu --support discrete'")
        super().__init__(path, pad, instance_name)
        self.speed, self.position = float(speed), 0.0
        self.bay = float(self._fmu.getReal([vr["bay"]])[0])
        self._fast = FastFMI2(self._fmu, [vr[n] for n in ROLLING_INPUTS],
                              [vr["rail_displacement"], vr["rail_velocity"]],
                              fresh_state=md.coSimulation.modelIdentifier == "RailTrackBay")
        self._n_in = 4

    def _sensitivity(self, x_end, h):
        """Sensitivities (2, 4) of the end rail displacement and velocity to the Taylor
        coefficients of the dynamic force over a step of ``h`` ending at position
        ``x_end``, through the FMU (steps from the equilibrium state at that position,
        less the static response there: w0 and its convection)."""
        Q, V = self.static_load, self.speed
        x0 = x_end - V * h
        self.to_equilibrium()
        w_eq, v_eq = self._fast.step(0.0, h, (Q, 0.0, 0.0, 0.0, x0, V))
        S = np.empty((2, 4))
        for j in range(4):
            scale = Q / h ** j * math.factorial(j)
            u = [Q, 0.0, 0.0, 0.0]
            u[j] += scale
            self.to_equilibrium()
            w, wv = self._fast.step(0.0, h, (*u, x0, V))
            S[:, j] = (w - w_eq) / scale, (wv - v_eq) / scale
        return S

    def hermite_table(self, h, make, n=HERMITE_TABLE):
        """``t_end -> (a, b, c, e, kd0_0, kd0_1, kv0_0, kv0_1)``: the hermite scheme's step
        constants (``make(S)``, :class:`railtrack.timedomain.cosim._HermiteStep`) from the
        sensitivities identified at ``n`` positions per bay, linear between them in the
        position at the step's end (the harness's hook for a time-varying track)."""
        self.checkpoint()
        rows = []
        for i in range(n):
            k = make(self._sensitivity(i / n * self.bay, h))
            rows.append((k.a, k.b, k.c, k.e, *k.kd0, *k.kv0))
        self.rollback()
        rows.append(rows[0])  # periodic
        x0, V, per = self.position, self.speed, n / self.bay

        def at(t_end):
            s = ((x0 + V * t_end) * per) % n
            i = int(s)
            f = s - i
            lo, hi = rows[i], rows[i + 1]
            return tuple(p + f * (q - p) for p, q in zip(lo, hi))
        return at

    def step(self, t, h, force, rate=0.0, rate2=0.0, rate3=0.0):
        x = self.position + self.speed * t
        try:
            w, wv = self._fast.step(t, h, (force, rate, rate2, rate3, x, self.speed))
        except Exception as exc:
            status = getattr(exc, "status", None)
            if status is None:
                raise
            raise RailtrackError(f"the bay FMU refused the step at t = {t:.9g} s (force "
                                 f"{force:.6g} N, wheel at {x:.6g} m): status {status}; the "
                                 "reason is in the FMU's log") from None
        return w, wv


def simulate_rolling(track, params, fits, roughness, duration, speed, step=None,
                     scheme="hermite", progress=None, ramp=0.0, output_interval=None,
                     tolerance=0.01, guard=True):
    """Couple the rolling bay track to the wheel and Hertz contact.

    ``track``: a :class:`RollingTrackFMU` at ``speed`` (m/s); ``fits``: the bay fits it
    was built from (the guard rails' model); ``roughness``: e.g. :class:`NoRoughness`.
    The other parameters are :func:`railtrack.timedomain.cosim.simulate`'s. Returns its
    :class:`~railtrack.timedomain.cosim.Run`, ``meta`` extended by the guard rails' info
    (:func:`rolling_step`), ``speed`` and ``bay``.
    """
    require(abs(track.speed - speed) <= 1e-12 * max(abs(speed), 1.0),
            f"the track rolls at {track.speed} m/s, the run at {speed} m/s")
    load = float(track.static_load)
    if guard:
        h, info = rolling_step(fits, params, speed, step, scheme, tolerance, roughness,
                               load=load)
    else:
        h, info = positive("--step", step, "s"), {}
    if abs(load - params.load) > 1e-9 * params.load:
        raise ParameterError(f"the bay FMU serves {load} N, the parameter set's load is "
                             f"{params.load} N")
    run = simulate(track, params, roughness, duration, h, scheme, progress, ramp,
                   output_interval, tolerance, guard=False, load=load)
    run.meta.update({k: v for k, v in info.items() if k != "tolerance"})
    run.meta.update({"speed": speed, "bay": fits.bay, "support": "discrete",
                     "track_reference_position": 0.0, "static_load_model": STATIC_LOAD_NOTE})
    if info:
        run.meta["tolerance"] = info["tolerance"]
    return run
