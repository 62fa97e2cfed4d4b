"""RailTrack: the track under one wheel as an FMI 2.0 co-simulation slave (PythonFMU).

Input ``contact_force`` (N, total compressive wheel-rail force); outputs
``rail_displacement`` (m, total: static deflection plus the dynamic part, positive
downward) and ``rail_velocity`` (m/s). The dynamic rail displacement is a state-space
model of the causal rail receptance of the chosen pad, linearised about the static load.

The models (any static load of the served range, the load-scheduled run with
``load_filter_frequency`` > 0, multi-port FMUs of N >= 2 wheels and their per-wheel loads
``static_load[j]``) are those of ``railtrack_fmu_models.py`` beside this file
(:func:`_load_models`). ``contact_force`` starts at ``static_load`` unless the host set it
before initialisation; a filtered load beyond the served range is warned once.

Over a step the force is the Taylor cubic about the step start
``F(t0 + τ) = F + Ḟ τ + F̈ τ²/2 + F⃛ τ³/6``: ``contact_force`` and the inputs
``contact_force_rate``, ``contact_force_rate2``, ``contact_force_rate3`` (start 0: a force
held over the step). The response to it is exact for the model; ``rail_velocity`` at the
step end includes the direct term of the force at the end, ``F(t0 + h)``.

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
import importlib.util
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
from pythonfmu import (Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real,
                       String)
from pythonfmu.enums import Fmi2Initial, Fmi2Status

MODELS_FILE = "railtrack_fmu_models.py"  # beside this file (railtrack_fmu_entry.py too)


def _load_models():
    """``railtrack_fmu_models.py`` beside this file, executed for this module (named after
    it, not put in ``sys.modules`` nor found on ``sys.path``): this module, which
    ``railtrack_fmu_entry.py`` loads once per process and per text of both files under a
    name of its own, keeps models of its own and their cache shared by its instances,
    whatever other FMU of the process has loaded."""
    spec = importlib.util.spec_from_file_location(f"{__name__}_models",
                                                  Path(__file__).with_name(MODELS_FILE))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_models = _load_models()
CACHE_SIZE, FIT_FOLDER, _Track = _models.CACHE_SIZE, _models.FIT_FOLDER, _models._Track
load_models, select_model, wheel_loads, Unserved = (
    _models.load_models, _models.select_model, _models.wheel_loads, _models.Unserved)
MESSAGES = 64  # distinct log texts kept: pythonfmu 0.7 keeps a reference to every text logged
_ERROR_CATEGORY = "logStatusError"
_WARNING_CATEGORY = "logStatusWarning"
_NON_FINITE = ("over a step of {!r} s the force's Taylor cubic (contact_force_rate, _rate2, "
               "_rate3) gives a non-finite state; take shorter steps or hold the force")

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
        # a bad resource must not raise here: instantiation would be fatal
        self._tracks, self._grids, self._load_error = load_models(folder)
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
        return wheel_loads(self._loads, self.static_load)

    def _select(self):
        """Activate the model of the chosen pad, static load and load filter; returns an
        error message or None."""
        key = self._key()
        if key == self._selected:
            return None
        F = self.static_load
        try:
            track, sched, grid = select_model(self._tracks, self._grids, self.n_ports, self.pad,
                                              F, self.load_filter_frequency, self._loads)
        except Unserved as exc:
            return str(exc)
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
        pair = self._cache.get(h)
        if pair is None:
            if len(self._cache) >= CACHE_SIZE:
                self._cache.clear()
            pair = self._cache[h] = track.step_map(h)
        step = track.step(pair, self._x, u, h)
        if step is None:  # state kept
            return self._refuse(_NON_FINITE.format(h))
        self._x, self._out = step
        self._time = current_time + h
        return True

    def _scheduled_step(self, current_time, h):
        sched = self._sched
        step = sched.step(self._x, self._xf, self._uin, h)
        if step is None:  # state kept
            return self._refuse(_NON_FINITE.format(h))
        X, xf, out = step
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
