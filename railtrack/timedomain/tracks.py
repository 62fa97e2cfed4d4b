"""The tracks the coupling steps: :class:`TrackFMU`, the track FMU driven through fmpy's
``FMU2Slave`` (inputs set, stepped, outputs read and its state saved and restored in direct
library calls, :class:`railtrack.fmu.fmicall.FastFMI2`), and :class:`InProcessTrack`, the same
fitted model stepped with numpy.
"""
import json
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from . import stepmap
from ..errors import RailtrackError
from ..fmu.fmicall import FastFMI2, FMIStatusError
from ..resources import scratch_dir
from .guards import _linear_track, served_load

__all__ = ["TrackFMU", "InProcessTrack", "CUBIC_INPUTS"]

CUBIC_INPUTS = ("contact_force", "contact_force_rate", "contact_force_rate2",
                "contact_force_rate3")
STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


def _static_load_range(md):
    """``(min, max)`` of ``static_load`` (N) that an FMU's model description publishes (its
    start value for a missing bound)."""
    sl = next(v for v in md.modelVariables if v.name == "static_load")
    return tuple(float(b) if b is not None else float(sl.start) for b in (sl.min, sl.max))


def _fmi2_cosimulation(path):
    """The model description of ``path``; :class:`RailtrackError` unless it is an FMI 2.0
    co-simulation FMU (the harness drives those through fmpy's ``FMU2Slave``)."""
    from fmpy import read_model_description
    md = read_model_description(str(path))
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise RailtrackError(f"{path} is an FMI {md.fmiVersion} FMU"
                             f"{'' if md.coSimulation else ' without co-simulation'}: the "
                             "harness drives FMI 2.0 co-simulation FMUs (RailTrack.fmu, "
                             "RailTrackNative.fmu)")
    return md


def _unpacked_digest(folder):
    """Parameter digest of an unpacked FMU this project built (None when it carries none)."""
    folder = Path(folder)
    for name in ("medium", "bogie"):
        try:
            return json.loads((folder / "resources" / "railtrack_fits" / f"{name}.json")
                              .read_text())["parameter_digest"]
        except (OSError, ValueError, KeyError):
            pass
    try:
        md = (folder / "modelDescription.xml").read_text(errors="replace")
    except OSError:
        return None
    m = re.search(r"parameter_digest[^0-9a-f]{0,8}([0-9a-f]{64})", md)
    return m.group(1) if m else None


def _safe_temp_root():
    """A folder for extracting FMUs whose path is ASCII with no ``%`` (PythonFMU crashes the
    host in ``fmi2Instantiate`` otherwise)."""
    for root in (tempfile.gettempdir(), "/tmp", str(Path.home())):
        if root.isascii() and "%" not in root and Path(root).is_dir():
            return root
    raise RailtrackError("no temporary folder with an ASCII path free of '%' to extract the "
                         "FMU into; set TMPDIR to one")


def _installed_pythonfmu(unzipped):
    """Import the installed PythonFMU, if any, before a PythonFMU slave runs in this process:
    the slave imports ``pythonfmu``, and without it in ``sys.modules`` it takes the copy in
    the FMU's resources, a folder removed when the FMU closes; a later ``build_fmu`` in the
    process then built from that copy an FMU without binaries. Not caught: Ctrl-C inside
    the import (an ImportError from the KeyboardInterrupt) is the user's interrupt."""
    import importlib.util
    if (Path(unzipped) / "resources" / "slavemodule.txt").is_file() and \
            importlib.util.find_spec("pythonfmu") is not None:
        import pythonfmu  # noqa: F401


class TrackFMU:
    """Thin driver of the track FMU through fmpy's ``FMU2Slave``: one instance, one wheel.

    ``step(t, h, F, F', F'', F''')`` steps with the Taylor cubic of the force (the three
    derivatives default to 0: a held force); ``checkpoint``/``rollback`` and
    ``to_equilibrium`` use the FMU state (fmi2GetFMUstate/fmi2SetFMUstate). ``static_load``
    (N): set before initialisation (default: the FMU's start value, the parameter set's
    load); an FMU that does not serve it is refused with its published range.
    ``load_filter_frequency`` (Hz): > 0 runs the FMU's load-following model
    (:mod:`railtrack.timedomain.loadprofile`); None or 0: the fixed-load model.
    ``wheel_loads`` (N, one per port of a multi-port FMU): its ``static_load[j]``, set
    before initialisation (``static_loads`` afterwards holds what the FMU took).
    """

    def __init__(self, path, pad="medium", instance_name="track", start_time=0.0,
                 static_load=None, load_filter_frequency=None, wheel_loads=None):
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave
        md = _fmi2_cosimulation(path)
        self.pad, self.path = pad, Path(path)
        self._unzipped = extract(str(path), unzipdir=scratch_dir(
            "railtrack_fmu_", _safe_temp_root(), keep=True))
        self.parameter_digest = _unpacked_digest(self._unzipped)
        """Parameter digest of the FMU as unpacked (what is stepped), None if it has none."""
        vr = {v.name: v.valueReference for v in md.modelVariables}
        beyond = None  # a load outside the range every pad serves, which this pad may serve
        if static_load is not None:
            lo, hi = _static_load_range(md)
            if not lo <= static_load <= hi:
                beyond = (f"the FMU {path} serves static_load {lo:.6g} to {hi:.6g} N with "
                          f"every pad (each pad up to its own limit), not {static_load:.6g} N "
                          f"with pad {pad!r}")
                if "contact_force[1]" in vr:  # one range for every wheel
                    raise RailtrackError(f"the FMU {path} serves static_load {lo:.6g} to "
                                         f"{hi:.6g} N, not {static_load:.6g} N" + (
                                             " (multi-port FMUs built without the bogie's "
                                             "load grid serve the parameter set's load only)"
                                             if lo == hi else " (every wheel at it)"))
        # several wheels: ports "contact_force[j]", ... (N = 1 FMUs keep the plain names)
        self.n_ports = N = 1 + sum(1 for j in range(2, len(vr) + 2)
                                   if f"contact_force[{j}]" in vr)
        sfx = [f"[{j}]" for j in range(1, N + 1)] if "contact_force[1]" in vr else [""]
        self.cubic = all(n + x in vr for n in CUBIC_INPUTS for x in sfx)
        if wheel_loads is not None:
            wheel_loads = [float(F) for F in wheel_loads]
            if len(wheel_loads) != N or any(f"static_load[{j}]" not in vr
                                            for j in range(1, N + 1)):
                raise RailtrackError(
                    f"the FMU {path} has no static_load[j] for {len(wheel_loads)} wheels "
                    "(per-wheel loads need a multi-port FMU built with the layout's load "
                    "grid: 'railtrack fit --load-grid --write --positions ...', then "
                    "'build-fmu')")
        self.stateful = bool(md.coSimulation.canGetAndSetFMUstate)
        try:
            _installed_pythonfmu(self._unzipped)
        except BaseException:  # Ctrl-C inside the import: the unpacked FMU goes too
            shutil.rmtree(self._unzipped, ignore_errors=True)
            raise
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._unzipped,
                              modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=instance_name)
        try:
            self._fmu.instantiate()
            self._fmu.setupExperiment(startTime=start_time)
            self._fmu.setString([vr["pad"]], [pad])
            if static_load is not None:
                self._fmu.setReal([vr["static_load"]], [float(static_load)])
            if load_filter_frequency:  # the load-following model (one-wheel FMUs)
                if "load_filter_frequency" not in vr:
                    raise RailtrackError(f"the FMU {path} has no load_filter_frequency")
                self._fmu.setReal([vr["load_filter_frequency"]], [float(load_filter_frequency)])
            if wheel_loads is not None:
                self._fmu.setReal([vr[f"static_load[{j + 1}]"] for j in range(N)], wheel_loads)
            self._fmu.enterInitializationMode()
            self._fmu.exitInitializationMode()
        except Exception as exc:
            shutil.rmtree(self._unzipped, ignore_errors=True)
            raise RailtrackError(beyond or f"cannot start the track FMU {path}: {exc}") from None
        self.w0, self.static_load = self._fmu.getReal([vr["static_deflection"], vr["static_load"]])
        if sfx == [""]:
            self.positions, self.w0_ports = np.zeros(1), np.array([self.w0])
        else:  # the wheels' positions and static deflections, m
            self.positions = np.array(self._fmu.getReal([vr[f"wheel_position{x}"] for x in sfx]))
            self.w0_ports = np.array(self._fmu.getReal([vr[f"static_deflection{x}"]
                                                        for x in sfx]))
        own = (np.array(self._fmu.getReal([vr[f"static_load{x}"] for x in sfx]))
               if all(f"static_load{x}" in vr for x in sfx) else np.zeros(N))
        self.static_loads = np.where(own > 0, own, self.static_load)
        """Each port's static load, N (a port's 0, the default, is the common one)."""
        # set + doStep + get and the FMU-state slot in direct library calls (fmpy's list API
        # costs 3-4x as much per step); statuses checked there, reworded below
        names = CUBIC_INPUTS if self.cubic else CUBIC_INPUTS[:1]
        self._n_in = len(names) * N  # all ports' forces, then their rates 1..3
        self._fast = FastFMI2(
            self._fmu, [vr[n + x] for n in names for x in sfx],
            [vr[n + x] for n in ("rail_displacement", "rail_velocity") for x in sfx],
            fresh_state=md.coSimulation.modelIdentifier == "RailTrack")  # PythonFMU: new state
        self._eq = None
        if self.stateful:
            self._eq = self._fmu.getFMUstate()

    def step_ports(self, t, h, U):
        """N-port step ``[t, t + h]``: ``U`` (4, N) the Taylor cubic of each port's force
        (total force N, then N/s, N/s², N/s³); returns total rail displacements and
        velocities at ``t + h``, arrays (N,)."""
        N = self.n_ports
        U = np.asarray(U, dtype=float)
        if self._n_in == N and np.any(U[1:]):
            raise RailtrackError(f"the FMU {self.path} has no contact_force_rate inputs")
        try:
            out = np.array(self._fast.step(t, h, U[:self._n_in // N].ravel().tolist()))
        except FMIStatusError as exc:
            raise RailtrackError(f"the track FMU refused the step at t = {t:.9g} s: status "
                                 f"{STATUS.get(exc.status, exc.status)}; the reason is in the "
                                 "FMU's log") from None
        return out[:N], out[N:]

    def step(self, t, h, force, rate=0.0, rate2=0.0, rate3=0.0):
        """Step ``[t, t + h]`` with ``F(t + τ) = force + rate τ + rate2 τ²/2 + rate3 τ³/6``
        (N, N/s, N/s², N/s³); returns total rail displacement and velocity at ``t + h``."""
        if self._n_in == 4:
            values = (force, rate, rate2, rate3)
        elif rate or rate2 or rate3:
            raise RailtrackError(f"the FMU {self.path} has no contact_force_rate inputs; "
                                 "rebuild it or use --scheme midpoint")
        else:
            values = (force,)
        try:
            w, wv = self._fast.step(t, h, values)
        except FMIStatusError as exc:  # above fmi2Warning: discard, error, fatal
            raise self.step_error(t, force, exc.status) from None
        return w, wv

    def step_error(self, t, force, status):
        """The error of a step at ``t`` (s) with ``force`` (N) that the FMU refused with
        FMI ``status`` (also raised for the compiled loop, :mod:`railtrack.timedomain.compiled`)."""
        return RailtrackError(f"the track FMU refused the step at t = {t:.9g} s (force "
                              f"{force:.6g} N): status {STATUS.get(status, status)}; "
                              "the reason is in the FMU's log")

    def state_error(self, which):
        """The error of a failed ``which = "save"`` or ``"restore"`` of the FMU state."""
        return RailtrackError(f"the track FMU {self.path} could not {which} its state")

    def checkpoint(self):
        """Remember the current FMU state (one slot, reused; for PythonFMU, which allocates
        a new state on every fmi2GetFMUstate, the previous one is freed first)."""
        try:
            self._fast.save_state()
        except FMIStatusError:
            raise self.state_error("save") from None

    def rollback(self):
        try:
            self._fast.restore_state()
        except FMIStatusError:
            raise self.state_error("restore") from None

    def to_equilibrium(self):
        """The state right after initialisation: the static equilibrium at the start time."""
        self._fmu.setFMUstate(self._eq)

    def close(self):
        """Free the instance and its unpacked files; a second call does nothing (a second
        fmi2FreeInstance aborted the host: "double free" or a segfault)."""
        if getattr(self, "_closed", False):
            return
        self._closed = True
        try:
            self._fast.free_state()
            if self._eq:
                self._fmu.freeFMUstate(self._eq)
            self._eq = None
            self._fmu.terminate()
            self._fmu.freeInstance()
        finally:
            shutil.rmtree(self._unzipped, ignore_errors=True)


class InProcessTrack:
    """The same fitted model stepped in-process with numpy (benchmark and tests).

    Exact for the Taylor cubic of the force (augmented matrix exponential per step size).
    ``load`` (N, default the parameter set's): the static load it is linearised at (the
    blend of the load-grid fits, as the FMU at that ``static_load``).
    """

    cubic = stateful = True

    def __init__(self, params, pad="medium", load=None):
        load = served_load(params, pad, load)
        self.pad = pad
        self.model, self.w0 = _linear_track(params, pad, load)
        self.static_load = load
        self._x = np.zeros(self.model.order)
        self._saved = self._x
        self._pairs = {}
        self._C, self._CA = self.model.C, self.model.C @ self.model.A
        self._CB = float(self.model.C @ self.model.B)

    def step(self, t, h, force, rate=0.0, rate2=0.0, rate3=0.0):
        pair = self._pairs.get(h)
        if pair is None:
            if len(self._pairs) >= 64:
                self._pairs.clear()
            pair = self._pairs[h] = stepmap.polynomial_hold(self.model.A, self.model.B, h)
        dF = force - self.static_load
        u = np.array([dF, rate, rate2, rate3])
        self._x = pair[0] @ self._x + pair[1] @ u
        end = dF + h * (rate + h * (rate2 / 2 + h * rate3 / 6))
        return (self.w0 + float(self._C @ self._x),
                float(self._CA @ self._x) + self._CB * end)

    def checkpoint(self):
        self._saved = self._x

    def rollback(self):
        self._x = self._saved

    def to_equilibrium(self):
        self._x = np.zeros(self.model.order)

    def close(self):
        pass
