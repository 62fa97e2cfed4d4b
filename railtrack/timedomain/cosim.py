"""Time-domain master: the track FMU, a rigid wheel and nonlinear Hertz contact, through fmpy.

Schemes (``scheme=``; the guard rails of :mod:`railtrack.timedomain.stepmap` apply to all):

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
    the static force, rolled back with get/set state) before the real step is taken.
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
import contextlib
import json
import math
import os
import re
import shutil
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import stepmap
from ..errors import ParameterError, RailtrackError, positive, require
from .excitation import PROFILE_F_TOP, Defect, Harmonics, Profile
from ..statespace.fits import load_fit, model_of
from ..fmu.fmicall import FastFMI2, FMIStatusError
from ..fmu.build import DEFAULT_OUT, FMU_NAME, build_fmu
from ..resources import scratch_dir
from ..track.hertz import contact_stiffness

__all__ = ["TrackFMU", "InProcessTrack", "ensure_fmu", "resolve_fmu", "Run", "simulate",
           "check_step", "top_frequency", "wheel_step", "served_load", "SCHEMES",
           "NATIVE_NAME", "build_lock", "open_track_fmu"]

SCHEMES = stepmap.SCHEMES
NATIVE_NAME = "RailTrackNative.fmu"
PROJECT_MODELS = ("RailTrack", "RailTrackNative", "RailTrackNative3")
CUBIC_INPUTS = ("contact_force", "contact_force_rate", "contact_force_rate2",
                "contact_force_rate3")
STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
MAX_DEPTH = 12  # event bisection: contact loss and recontact located to h/4096


def wheel_step(u, v, force, load, mass, h):
    """Rigid wheel ``M ü = Q − F`` over one step with ``force`` held: exact, ``(u, v)`` after.

    ``u`` (m) and ``v`` (m/s) at the step's start, ``force`` F and ``load`` Q in N, ``mass``
    M in kg, step ``h`` in s (docs/model.md section 7). Used by the held-force schemes and
    by the hermite scheme's free flight; tested against the closed form in tests/test_wheel.py.
    """
    acc = (load - force) / mass
    return u + h * v + 0.5 * h * h * acc, v + h * acc


def served_load(params, pad, load=None):
    """The static wheel load of a run, N: ``load``, or the parameter set's when ``None``.

    Checked against the loads the track model serves with ``pad`` (the load fits' range,
    :mod:`railtrack.statespace.loadfits`) before anything is built: :class:`ParameterError` naming
    ``--load`` and the range otherwise.
    """
    if load is None:
        return float(params.load)
    from ..errors import number
    from ..statespace.loadfits import read_load_fits
    F = number("--load", load, "N")
    doc = read_load_fits(params, pad)
    lo, hi = float(doc["load_min"]), float(doc["load_max"])
    if not lo <= F <= hi:
        shown = f"{F:.6g}"
        if lo <= float(shown) <= hi:  # just beyond an end: 6 digits would show the end itself
            shown = repr(F)
        raise ParameterError(f"--load {shown} N is outside the loads served with pad {pad!r}: "
                             f"allowed {lo:.6g} to {hi:.6g} N")
    return F


def _linear_track(params, pad, load):
    """``(model, w0)``: the fitted track linearised at ``load`` (N): today's fixed-load fit
    at the parameter set's load, else the blend of the load-grid fits there."""
    if load == params.load:
        doc = load_fit(params, pad)
        return model_of(doc), doc["static_deflection"]
    from ..statespace.loadfits import LoadFits, read_load_fits
    fits = LoadFits.from_document(read_load_fits(params, pad))
    return fits.model(load), float(fits.static_deflection(load))


# --- which FMU -------------------------------------------------------------------------------

def _fmu_identity(path):
    """``(model name, parameter digest)`` of an FMU this project built, else ``None``."""
    try:
        with zipfile.ZipFile(path) as z:
            md = z.read("modelDescription.xml").decode("utf-8", "replace")
            names = set(re.findall(r'(?:modelName|modelIdentifier)="([^"]*)"', md))
            name = sorted(names & set(PROJECT_MODELS))
            if not name:
                return None
            try:
                digest = json.loads(z.read("resources/railtrack_fits/medium.json"))[
                    "parameter_digest"]
            except KeyError:  # a native FMU may carry its digest in the description only
                m = re.search(r"parameter_digest[^0-9a-f]{0,8}([0-9a-f]{64})", md)
                digest = m.group(1) if m else None
            return name[0], digest
    except (OSError, ValueError, zipfile.BadZipFile):
        return None


fmu_identity = _fmu_identity  # public name: the output checks of build-fmu use it


def _same_fits(path, params):
    """Whether the FMU at ``path`` serves this parameter set's fits: by its parameter digest
    when it carries one, else through FMI (static load and deflection of every pad)."""
    ident = _fmu_identity(path)
    if ident is None:
        return False
    if ident[1] is not None:
        return ident[1] == params.digest
    from ..track.parameters import PAD_NAMES
    try:
        for pad in PAD_NAMES:
            doc = load_fit(params, pad)
            track = TrackFMU(path, pad)
            try:
                got = (track.w0, track.static_load)
            finally:
                track.close()
            if not all(math.isclose(g, w, rel_tol=1e-12) for g, w in zip(
                    got, (doc["static_deflection"], doc["static_load"]))):
                return False
    except RailtrackError:
        return False
    return True


def _static_load_range(md):
    """``(min, max)`` of ``static_load`` (N) that an FMU's model description publishes (its
    start value for a missing bound)."""
    sl = next(v for v in md.modelVariables if v.name == "static_load")
    return tuple(float(b) if b is not None else float(sl.start) for b in (sl.min, sl.max))


def _serves_load_range(path):
    """Whether the FMU publishes a range of static loads (min < max: built since the
    load-grid fits; an older build serves the parameter set's load only)."""
    from fmpy import read_model_description
    try:
        lo, hi = _static_load_range(read_model_description(str(path)))
    except Exception:  # unreadable or foreign: not a current build, so it is rebuilt
        return False
    return lo < hi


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


def ensure_fmu(params, path=None, progress=None):
    """Path of a PythonFMU built from the current fits.

    Without ``path``: ``fmu_build/RailTrack.fmu``, (re)built there when missing or stale.
    With ``path``: used when it is an FMU this project built for the same parameters; built
    there when nothing is at ``path``; anything else is refused (never overwritten). Only
    ``path`` itself is written, never other files in its folder.
    """
    if path is None:
        path = DEFAULT_OUT / FMU_NAME
        if not _same_fits(path, params) or not _serves_load_range(path):
            if progress:
                progress(f"building {path}")
            build_fmu(path.parent, params.source)
        return path
    path = Path(path)
    if path.exists() or path.is_symlink():
        ident = _fmu_identity(path)
        if ident is None:
            raise ParameterError(f"--fmu {path} is not an FMU built by railtrack; refusing to "
                                 "use or overwrite it")
        _fmi2_cosimulation(path)
        if not _same_fits(path, params):
            raise ParameterError(f"--fmu {path} was built for other parameters than "
                                 f"{params.source}; rebuild it with 'railtrack build-fmu' "
                                 "(it is not overwritten)")
        return path
    require(path.suffix == ".fmu", f"--fmu must name a .fmu file, got {path}")
    require(path.parent.is_dir(), f"--fmu folder {path.parent} does not exist")
    if progress:
        progress(f"building {path}")
    try:
        with scratch_dir("railtrack_build_", path.parent) as tmp:
            built = build_fmu(tmp, params.source)
            built.replace(path)
    except OSError as exc:
        raise ParameterError(f"--fmu {path}: cannot build the FMU there ({exc.strerror})") \
            from None
    return path


def resolve_fmu(params, spec="python", progress=None):
    """``--fmu python|native|PATH`` → path of the FMU to run (built when needed)."""
    spec = "python" if spec is None else str(spec)
    if spec == "python":
        return ensure_fmu(params, None, progress)
    if spec == "native":
        from ..fmu import build as fmu_module
        path = DEFAULT_OUT / NATIVE_NAME
        if not _same_fits(path, params):
            try:
                build_fmus = fmu_module.build_fmus
            except AttributeError:
                raise RailtrackError("native FMUs not available in this build") from None
            if progress:
                progress(f"building {path}")
            path = Path(build_fmus(DEFAULT_OUT, params.source, kinds=("native",))["native"])
        return path
    return ensure_fmu(params, spec, progress)


@contextlib.contextmanager
def build_lock(folder=None):
    """Hold an exclusive lock on an FMU build folder (default :data:`DEFAULT_OUT`).

    Two runs with different parameter sets share ``fmu_build/RailTrack.fmu``: each checks,
    (re)builds and unpacks it under this lock, so that none steps the other's model. A
    folder that cannot be created or written is used without a lock (the digest check
    after loading, :func:`open_track_fmu`, still holds). Waits while another process
    holds it.
    """
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, the digest check after loading remains
        yield
        return
    folder = Path(DEFAULT_OUT if folder is None else folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(folder / ".railtrack.lock", os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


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


def open_track_fmu(params, resolve, pad="medium", static_load=None, load_filter_frequency=None):
    """:class:`TrackFMU` of the FMU ``resolve()`` returns (its path; built when needed),
    checked, built and unpacked under :func:`build_lock`, then checked again: the unpacked
    FMU must carry ``params.digest`` (a run never steps another parameter set's model).
    One retry when another process replaced it in between; :class:`RailtrackError` after.
    """
    for attempt in range(2):
        with build_lock():
            track = TrackFMU(resolve(), pad, static_load=static_load,
                             load_filter_frequency=load_filter_frequency)
        got = track.parameter_digest
        if got is None or got == params.digest:
            return track
        track.close()
    raise RailtrackError(f"the FMU {track.path} was replaced while it was loaded (it carries "
                         f"parameter digest {got[:12]}…, this run's is {params.digest[:12]}…): "
                         "another run rebuilt it; run again")


def _safe_temp_root():
    """A folder for extracting FMUs whose path is ASCII with no ``%`` (PythonFMU crashes the
    host in ``fmi2Instantiate`` otherwise)."""
    for root in (tempfile.gettempdir(), "/tmp", str(Path.home())):
        if root.isascii() and "%" not in root and Path(root).is_dir():
            return root
    raise RailtrackError("no temporary folder with an ASCII path free of '%' to extract the "
                         "FMU into; set TMPDIR to one")


# --- tracks -----------------------------------------------------------------------------------

class TrackFMU:
    """Thin driver of the track FMU through fmpy's ``FMU2Slave``: one instance, one wheel.

    ``step(t, h, F, F', F'', F''')`` steps with the Taylor cubic of the force (the three
    derivatives default to 0: a held force); ``checkpoint``/``rollback`` and
    ``to_equilibrium`` use the FMU state (fmi2GetFMUstate/fmi2SetFMUstate). ``static_load``
    (N): set before initialisation (default: the FMU's start value, the parameter set's
    load); an FMU that does not serve it is refused with its published range.
    ``load_filter_frequency`` (Hz, one wheel): > 0 runs the FMU's load-following model
    (:mod:`railtrack.timedomain.loadprofile`); None or 0: the fixed-load model.
    """

    def __init__(self, path, pad="medium", instance_name="track", start_time=0.0,
                 static_load=None, load_filter_frequency=None):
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
        self.stateful = bool(md.coSimulation.canGetAndSetFMUstate)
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
            raise RailtrackError(f"the track FMU refused the step at t = {t:.9g} s (force "
                                 f"{force:.6g} N): status {STATUS.get(exc.status, exc.status)}; "
                                 "the reason is in the FMU's log") from None
        return w, wv

    def checkpoint(self):
        """Remember the current FMU state (one slot, reused; for PythonFMU, which allocates
        a new state on every fmi2GetFMUstate, the previous one is freed first)."""
        try:
            self._fast.save_state()
        except FMIStatusError:
            raise RailtrackError(f"the track FMU {self.path} could not save its state") from None

    def rollback(self):
        try:
            self._fast.restore_state()
        except FMIStatusError:
            raise RailtrackError(f"the track FMU {self.path} could not restore its state") \
                from None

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


# --- guard rails --------------------------------------------------------------------------------

def top_frequency(roughness):
    """Highest frequency (Hz) of the roughness content: the top harmonic; for a defect its
    fundamental ``V/L`` (the dip's spectrum falls as f⁻³ beyond); for a measured profile the
    model's top band (``PROFILE_F_TOP``, which the profile must resolve)."""
    if isinstance(roughness, Harmonics):
        return float(np.max(roughness.f))
    if isinstance(roughness, Defect):
        return roughness.speed / roughness.length
    if isinstance(roughness, Profile):  # profiles are required to resolve the model's band
        return PROFILE_F_TOP
    return getattr(roughness, "top_frequency", None)


def _analysis(params, pad, load=None):
    load = params.load if load is None else load
    ss = _linear_track(params, pad, load)[0]
    return ss, params.wheel_mass, float(contact_stiffness(params.contact_constant, load))


def check_step(params, pad, roughness, step, scheme, tolerance=0.01, load=None):
    """Refuse what the coupling cannot do before the run; choose the step when it is ``None``.

    ``load`` (N): the static wheel load the track and the contact are linearised at
    (default: the parameter set's).

    Returns ``(step, info)``: ``info`` holds ``spectral_radius``, ``top_frequency`` (Hz),
    ``predicted_error`` (linearised, at the top frequency) and ``step_chosen``.
    Raises :class:`ParameterError`: roughness above the step's Nyquist frequency, or a step
    whose linearised step map has spectral radius ≥ 1 (the message names the limit).
    """
    require(scheme in SCHEMES, f"--scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    tolerance = positive("--tolerance", tolerance)
    f_top = top_frequency(roughness)
    model = _analysis(params, pad, load)
    chosen = step is None
    if chosen:
        require(f_top is not None, "--step is needed for this roughness (no top frequency)")
        broadband = isinstance(roughness, Profile) or (isinstance(roughness, Harmonics)
                                                         and roughness.f.size > 1)
        f_low = 20.0 if broadband else None  # the tolerance holds on 20 Hz … f_top
        step = stepmap.largest_step(*model, scheme, f_top, tolerance, f_low=f_low)
    h = positive("--step", step, "s")
    if f_top is not None and f_top >= 0.5 / h:
        raise ParameterError(f"the roughness reaches {f_top:.6g} Hz, at or above the Nyquist "
                             f"frequency {0.5 / h:.6g} Hz of --step {h:g} s; use --step < "
                             f"{0.5 / f_top:.3g} s")
    rho = stepmap.spectral_radius(*model, h, scheme)
    if rho >= 1:
        limit = stepmap.stability_limit(*model, scheme, h_max=h)  # h is unstable: below it
        hint = ("" if scheme == "hermite" or stepmap.spectral_radius(*model, h, "hermite") >= 1
                else " (--scheme hermite is stable at this step)")
        raise ParameterError(f"--step {h:g} s is unstable with the {scheme} scheme (spectral "
                             f"radius {rho:.4g} of its linearised step map); it is stable up "
                             f"to {limit:g} s{hint}")
    err = (float(stepmap.step_error(*model, h, scheme, [f_top])[0])
           if f_top is not None and f_top < 0.5 / h else None)
    return h, {"spectral_radius": rho, "top_frequency": f_top, "predicted_error": err,
               "step_chosen": chosen, "tolerance": tolerance}


# --- roughness and its rate ---------------------------------------------------------------------

def _rate_of(roughness):
    """A function ``t -> r'(t)`` (m/s) for the roughness kinds railtrack makes (or the
    roughness' own ``rate``, e.g. :class:`railtrack.timedomain.loadprofile.ProfileRoughness`)."""
    if callable(getattr(roughness, "rate", None)):
        return roughness.rate
    if isinstance(roughness, Harmonics):
        d = Harmonics(roughness.f, roughness.amplitude * 2 * np.pi * roughness.f,
                      roughness.phase + np.pi / 2, roughness.period)
        return d.sample
    if isinstance(roughness, Defect):
        def rate(t):
            s = np.asarray(t, dtype=float) * roughness.speed - roughness.start
            if roughness.kind == "flat":
                s = np.where(s >= 0, np.mod(s, 2 * np.pi * roughness.wheel_radius), s)
            inside = (s >= 0) & (s <= roughness.length)
            k = 2 * np.pi / roughness.length
            return np.where(inside, -0.5 * roughness.depth * k * roughness.speed
                            * np.sin(k * s), 0.0)
        return rate

    def rate(t, dt=1e-7):  # any other roughness: central difference
        t = np.asarray(t, dtype=float)
        return (roughness.sample(t + dt) - roughness.sample(t - dt)) / (2 * dt)
    return rate


def _ramped(roughness, ramp):
    """``t -> (r, r')`` with the raised-cosine fade-in over ``ramp`` s."""
    rate = _rate_of(roughness)

    def at(t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        r, dr = roughness.sample(t), rate(t)
        if ramp > 0:
            inside = t < ramp
            w = np.where(inside, 0.5 * (1 - np.cos(np.pi * t / ramp)), 1.0)
            dw = np.where(inside, 0.5 * np.pi / ramp * np.sin(np.pi * t / ramp), 0.0)
            r, dr = r * w, dr * w + r * dw
        return r, dr
    return at


# --- the run ------------------------------------------------------------------------------------

@dataclass
class Run:
    """Time series of a coupled run (rows at the output points, every step by default).

    ``contact_force[k]``: hermite: the force at ``t_k``; midpoint/explicit: the force held
    over ``[t_k, t_k + h]``. ``contact_lost[k]``: the contact was open somewhere since the
    previous row. Displacements are totals, positive downward: the rail's static deflection
    plus its dynamic part, and for the wheel centre the rail's static deflection plus the
    static contact approach ``δ0`` plus its dynamic part.
    """

    time: np.ndarray
    contact_force: np.ndarray
    wheel_displacement: np.ndarray
    rail_displacement: np.ndarray
    wheel_velocity: np.ndarray
    rail_velocity: np.ndarray
    roughness: np.ndarray
    contact_lost: np.ndarray
    wall_time: float
    """Seconds spent in the stepping loop."""
    meta: dict

    def columns(self):
        return {k: getattr(self, k) for k in (
            "time", "contact_force", "wheel_displacement", "rail_displacement", "roughness",
            "contact_lost", "wheel_velocity", "rail_velocity")}


class _Recorder:
    """Rows every ``every`` steps; extremes and contact loss over every step."""

    def __init__(self, n, every):
        self.every = every
        m = n // every + 1
        self.cols = [np.empty(m) for _ in range(7)]
        self.lost = np.zeros(m, dtype=np.int8)
        self.lost_since = False
        self.fmax, self.fmin, self.any_lost = -math.inf, math.inf, False
        self.events = []  # (time, "loss" | "contact")
        self._open = False

    def contact(self, t, open_):
        """Note the contact state at time ``t``; a change is an event."""
        if open_ != self._open:
            self.events.append((t, "loss" if open_ else "contact"))
            self._open = open_

    def note(self, F, lost):
        if F > self.fmax:
            self.fmax = F
        if F < self.fmin:
            self.fmin = F
        if lost:
            self.lost_since = self.any_lost = True

    def row(self, k, values):
        if k % self.every == 0:
            j = k // self.every
            for col, v in zip(self.cols, values):
                col[j] = v
            self.lost[j] = self.lost_since
            self.lost_since = False


def run_grid(track, params, duration, h, output_interval=None, load=None):
    """Steps ``n`` of a run and the rows' stride ``every`` (``output_interval`` a whole
    number of steps); refuses a track linearised about another load than the wheel's."""
    n = int(round(duration / h))
    require(n >= 1, f"--duration ({duration} s) must be at least one --step ({h} s)")
    require(n <= 50_000_000, f"--duration/--step gives {n} steps; at most 5e7 are allowed")
    every = 1
    if output_interval is not None:
        oi = positive("--output-interval", output_interval, "s")
        every = int(round(oi / h))
        require(every >= 1 and abs(every * h - oi) <= 1e-9 * oi,
                f"--output-interval ({oi} s) must be a whole number of steps ({h} s)")
    Q = params.load if load is None else load
    if abs(track.static_load - Q) > 1e-9 * Q:
        raise ParameterError(f"the track was linearised about {track.static_load} N but the "
                             f"wheel load is {Q} N")
    return n, every


def simulate(track, params, roughness, duration, step=None, scheme="hermite", progress=None,
             ramp=0.0, output_interval=None, tolerance=0.01, guard=True, load=None):
    """Couple ``track`` to the wheel and Hertz contact.

    Parameters
    ----------
    track : TrackFMU or InProcessTrack
    params : TrackParameters
        Wheel mass, contact constant and static load.
    roughness : object with ``sample(t)``
        Roughness (m) along the path, as a function of time.
    duration : float
        Simulated time, s.
    step : float or None
        Communication step, s; ``None``: the largest step meeting ``tolerance`` at the
        roughness' top frequency (:func:`check_step`).
    scheme : {"hermite", "midpoint", "explicit"}
        Coupling (module docstring).
    progress : callable, optional
        Called with the number of steps done, about 100 times.
    ramp : float
        Fade the roughness in over this time (s, raised cosine), so that a roughness
        which is not zero at t = 0 does not start with an impact.
    output_interval : float, optional
        Time between recorded rows, s, a whole number of steps (default: every step).
    guard : bool
        Refuse unstable steps and roughness above Nyquist (:func:`check_step`).
    load : float, optional
        Static wheel load, N (default: the parameter set's): the wheel's weight, the
        static contact approach and the load ``track`` must be linearised at.
    """
    duration = positive("--duration", duration, "s")
    require(scheme in SCHEMES, f"--scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    if guard:
        h, info = check_step(params, track.pad, roughness, step, scheme, tolerance, load)
    else:
        h, info = positive("--step", step, "s"), {}
    n, every = run_grid(track, params, duration, h, output_interval, load)
    M, C_c = params.wheel_mass, params.contact_constant
    Q = params.load if load is None else float(load)
    if scheme == "hermite":
        require(track.cubic and track.stateful,
                f"the FMU {getattr(track, 'path', '')} has no contact_force_rate inputs or no "
                "FMU state: rebuild it, or use --scheme midpoint")
    rec = _Recorder(n, every)
    rough_at = _ramped(roughness, ramp)
    delta0 = (Q / C_c) ** (2 / 3)
    report = max(n // 100, 1)
    t0 = time.perf_counter()
    loop = _hermite if scheme == "hermite" else _held
    loop(track, rough_at, n, h, M, Q, C_c, delta0, scheme, rec, progress, report)
    wall = time.perf_counter() - t0
    t, F, u, w, v, wv, r = rec.cols
    meta = {"steps": n, "step": h, "duration": round(n * h, 12), "scheme": scheme, "ramp": ramp,
            "output_interval": every * h, "wheel_mass": M, "static_load": Q,
            "contact_constant": C_c, "delta0": delta0, "static_rail_deflection": track.w0,
            "max_contact_force": rec.fmax, "min_contact_force": rec.fmin,
            "contact_lost": rec.any_lost, "contact_events": rec.events,
            "contact_force_at": "step end" if scheme == "hermite" else "held over the step",
            **{k: v for k, v in info.items() if k != "tolerance"}}
    if info:
        meta["tolerance"] = info["tolerance"]
    return Run(t, F, u, w, v, wv, r, rec.lost, wall, meta)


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
        self.kd0, self.kv0 = (Kd @ T0).tolist(), (Kv @ T0).tolist()


def _hermite(track, rough_at, n, h, M, Q, C_c, delta0, scheme, rec, progress, report):
    """The implicit cubic Hermite coupling (module docstring)."""
    w0 = track.w0
    consts = {}

    def const(hs):
        c = consts.get(hs)
        if c is None:
            c = consts[hs] = _HermiteStep(_identify(track, hs, Q, w0), hs, M)
        return c

    nodes = np.arange(n + 1) * h
    r_nodes, dr_nodes = (x.tolist() for x in rough_at(nodes))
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
        # free response (static force over the step) and the rolled-back FMU
        wf, wvf = track.step(t, hs, Q if in_contact else 0.0)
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
    for kstep in range(n):
        t = kstep * h
        rec.row(kstep, (t, F, w0 + delta0 + du, w0 + dw, dv, dwv, r_nodes[kstep]))
        r1, dr1 = r_nodes[kstep + 1], dr_nodes[kstep + 1]
        done = False
        if vary is not None:
            a, b, c, e, kd00, kd01, kv00, kv01 = vary(t + h)
            E, Bc = 1.5 * e * C_c, 1.5 * b * C_c
            c4, c3 = C_c * (a * E - Bc * c), -(a * C_c + E)
        if F > 0.0:
            ckpt()
            wf, wvf = tstep(t, h, Q)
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
    rec.row(n, (n * h, F, w0 + delta0 + du, w0 + dw, dv, dwv, r_nodes[n]))


def _hermite_max(d0, dd0, d1, dd1, h):
    """Largest value on [0, h] of the cubic Hermite interpolant of (d0, d0') and (d1, d1')."""
    s = np.linspace(0.0, 1.0, 17)
    h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
    h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
    return float(np.max(d0 * h00 + h * dd0 * h10 + d1 * h01 + h * dd1 * h11))
