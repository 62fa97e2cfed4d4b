"""Time-domain master: the track FMU, a rigid wheel and nonlinear Hertz contact, through fmpy.

The loops are in :mod:`railtrack.timedomain.schemes`, the guard rails in
:mod:`railtrack.timedomain.guards`, the tracks (FMU wrapper, in-process model) in
:mod:`railtrack.timedomain.tracks`; this module resolves which FMU runs and drives the run.
Every name it has always offered is still importable from here.

Schemes: ``hermite`` (default; implicit, fourth order in the force), ``midpoint`` and
``explicit`` (held forces), described in :mod:`railtrack.timedomain.schemes`.
"""
import contextlib
import json
import math
import os
import re
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParameterError, RailtrackError, positive, require
from ..statespace.fits import load_fit
from ..fmu.build import DEFAULT_OUT, FMU_NAME, build_fmu
from ..fmu.sources import built_from_current_sources
from ..resources import scratch_dir
from .excitation import _ramped, _rate_of  # noqa: F401  (importable from here since before)
from .guards import (SCHEMES, _analysis, _linear_track, check_step, served_load,  # noqa: F401
                     top_frequency)
from .schemes import (MAX_DEPTH, _HermiteStep, _held, _hermite, _hermite_maps,  # noqa: F401
                      _hermite_max, _identify, wheel_step)
from .tracks import (CUBIC_INPUTS, STATUS, InProcessTrack, TrackFMU,  # noqa: F401
                     _fmi2_cosimulation, _safe_temp_root, _static_load_range, _unpacked_digest)

__all__ = ["TrackFMU", "InProcessTrack", "ensure_fmu", "resolve_fmu", "Run", "simulate",
           "check_step", "top_frequency", "wheel_step", "served_load", "SCHEMES",
           "NATIVE_NAME", "build_lock", "open_track_fmu"]

NATIVE_NAME = "RailTrackNative.fmu"
PROJECT_MODELS = ("RailTrack", "RailTrackNative", "RailTrackNative3")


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


def _serves_load_range(path):
    """Whether the FMU publishes a range of static loads (min < max: built since the
    load-grid fits; an older build serves the parameter set's load only)."""
    from fmpy import read_model_description
    try:
        lo, hi = _static_load_range(read_model_description(str(path)))
    except Exception:  # unreadable or foreign: not a current build, so it is rebuilt
        return False
    return lo < hi


def ensure_fmu(params, path=None, progress=None):
    """Path of a PythonFMU built from the current fits.

    Without ``path``: ``fmu_build/RailTrack.fmu``, (re)built there when missing or stale.
    With ``path``: used when it is an FMU this project built for the same parameters; built
    there when nothing is at ``path``; anything else is refused (never overwritten). Only
    ``path`` itself is written, never other files in its folder.
    """
    if path is None:
        path = DEFAULT_OUT / FMU_NAME
        if not (_same_fits(path, params) and _serves_load_range(path)
                and built_from_current_sources(path)):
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
        if not (_same_fits(path, params) and built_from_current_sources(path)):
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


def open_track_fmu(params, resolve, pad="medium", static_load=None, load_filter_frequency=None,
                   wheel_loads=None):
    """:class:`TrackFMU` of the FMU ``resolve()`` returns (its path; built when needed),
    checked, built and unpacked under :func:`build_lock`, then checked again: the unpacked
    FMU must carry ``params.digest`` (a run never steps another parameter set's model).
    One retry when another process replaced it in between; :class:`RailtrackError` after.
    """
    for attempt in range(2):
        with build_lock():
            track = TrackFMU(resolve(), pad, static_load=static_load,
                             load_filter_frequency=load_filter_frequency,
                             wheel_loads=wheel_loads)
        got = track.parameter_digest
        if got is None or got == params.digest:
            return track
        track.close()
    raise RailtrackError(f"the FMU {track.path} was replaced while it was loaded (it carries "
                         f"parameter digest {got[:12]}…, this run's is {params.digest[:12]}…): "
                         "another run rebuilt it; run again")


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
             ramp=0.0, output_interval=None, tolerance=0.01, guard=True, load=None,
             master="auto"):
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
    master : {"auto", "python"}
        ``auto``: the hermite scheme's regular steps in compiled code where it can be
        built and the track is a one-wheel native FMU (:mod:`railtrack.timedomain.compiled`),
        else in Python; ``python``: always in Python (the reference). The same results to
        round-off; ``meta["master"]`` says which ran, ``meta["master_note"]`` why not compiled.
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
    require(master in ("auto", "python"), f"master must be auto or python, got {master!r}")
    factory, note = None, None
    if scheme == "hermite":
        if master == "auto" and getattr(track, "hermite_table", None) is None:
            from .compiled import hermite_master
            factory, note = hermite_master(track)
        else:
            note = "master='python'" if master == "python" else "a time-varying track"
        _hermite(track, rough_at, n, h, M, Q, C_c, delta0, scheme, rec, progress, report,
                 master=factory)
    else:
        _held(track, rough_at, n, h, M, Q, C_c, delta0, scheme, rec, progress, report)
    wall = time.perf_counter() - t0
    t, F, u, w, v, wv, r = rec.cols
    meta = {"steps": n, "step": h, "duration": round(n * h, 12), "scheme": scheme, "ramp": ramp,
            "output_interval": every * h, "wheel_mass": M, "static_load": Q,
            "contact_constant": C_c, "delta0": delta0, "static_rail_deflection": track.w0,
            "max_contact_force": rec.fmax, "min_contact_force": rec.fmin,
            "contact_lost": rec.any_lost, "contact_events": rec.events,
            "contact_force_at": "step end" if scheme == "hermite" else "held over the step",
            "master": "python" if factory is None else "compiled",
            "compiled_steps": 0 if factory is None else factory.taken[0],
            **({"master_note": note} if factory is None and note else {}),
            **{k: v for k, v in info.items() if k != "tolerance"}}
    if info:
        meta["tolerance"] = info["tolerance"]
    return Run(t, F, u, w, v, wv, r, rec.lost, wall, meta)
