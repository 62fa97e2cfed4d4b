"""Checks and labels the commands share (issue 24): what an output was computed with
(:func:`provenance`), warnings for results outside the model (:func:`warn`, the
``warnings`` key), refusals of options that change nothing and of inputs outside the
model's limits, Ctrl-C while an FMU runs (:class:`Deferred`), and the FMU files a build
may replace (:func:`check_fmu_outputs`). Used by the command modules of
:mod:`railtrack.cli`.
"""
from pathlib import Path

import numpy as np

from . import interrupts
from ..errors import ParameterError
from ..outputs import check_file
from .output import log

__all__ = ["MAX_SPEED_KMH", "MAX_ROUGHNESS", "warn", "warnings_of", "provenance",
           "provenance_line", "add_missing", "check_rail_deflection", "check_dynamic_force",
           "profile_lines", "Deferred", "levels_cover", "refuse_unused", "checked_duration",
           "check_fmu_outputs"]


MAX_SPEED_KMH = 500.0
"""Largest ``--speed``, km/h: above the fastest trains in service (~350 km/h) with margin;
the model (a rigid wheel on a linear track, roughness as a moving irregularity) is not
meant for more."""
MAX_ROUGHNESS = 0.01
"""Largest ``--amplitude`` and ``--depth``, m: 10 mm, several times the deepest wheel flat;
a larger value is metres typed for millimetres."""


def warn(args, text):
    """A result outside the model's validity: ``railtrack: warning: ...`` on stderr, and
    kept in ``args.warnings`` for the outputs' ``warnings`` key."""
    if text not in getattr(args, "warnings", []):
        log(f"railtrack: warning: {text}")
        args.warnings = [*getattr(args, "warnings", []), text]


def warnings_of(args):
    return list(getattr(args, "warnings", []))


def provenance(args, p, load=None, **extra):
    """What an output was computed with, as JSON keys: the parameter set (``parameter_set``
    its file, as in the simulate sidecar; ``parameter_set_name``; ``parameter_digest``),
    the static ``load`` (N), ``extra`` (pad, damping, speed, ...) and the ``warnings``."""
    return {"parameter_set": p.source, "parameter_set_name": p.name,
            "parameter_digest": p.digest, "load": float(p.load if load is None else load),
            **extra, "warnings": warnings_of(args)}


def provenance_line(doc):
    """The ``# ...`` comment line of a text table naming what it was computed with."""
    parts = [f"parameter set {doc['parameter_set_name']} (digest {doc['parameter_digest'][:12]})",
             f"load {doc['load']:.6g} N"]
    parts += [f"pad {doc['pad']}"] if "pad" in doc else []
    parts += [f"damping {doc['damping']}"] if "damping" in doc else []
    parts += [f"{doc['speed'] * 3.6:.6g} km/h"] if doc.get("speed") is not None else []
    if "roughness_source" in doc:
        parts.append(f"roughness {doc['roughness_source']['name']}")
    return "computed with: " + ", ".join(parts)


def add_missing(doc, extra):
    """``doc`` with the keys of ``extra`` it does not have yet (existing keys stay)."""
    return {**doc, **{k: v for k, v in extra.items() if k not in doc}}


def check_rail_deflection(args, p, pad, run):
    """A run whose rail deflection passes the applicability limit of the pad's bilinear
    law (``w_limit``) left the model: warned (``simulate --amplitude 1``, metres typed for
    millimetres, put the rail at 899 mm without a word)."""
    limit = p.variant(pad).w_limit
    worst = float(np.max(run.rail_displacement))
    if worst > limit:
        warn(args, f"the rail deflection reaches {worst * 1e3:.4g} mm, beyond the applicability "
                   f"limit {limit * 1e3:.4g} mm of the {pad} pad's bilinear law: the result is "
                   "outside the model")


def check_dynamic_force(args, contact_force_rms, load):
    """The linear frequency domain's premise, a contact that never opens, against its result:
    the total rms dynamic force (N; over the bands, per wheel along the first axis) above a
    third of the static ``load`` (N) is warned (3-sigma peaks open the contact), above the
    load itself refused (the contact must open: the linear result is meaningless)."""
    total = np.sqrt(np.sum(np.asarray(contact_force_rms, dtype=float) ** 2, axis=-1))
    worst = float(np.max(total))
    what = (f"the dynamic contact force is {worst:.4g} N rms over the bands under a static "
            f"load of {load:.6g} N")
    if worst > load:
        raise ParameterError(f"{what}: the contact must open, so the linear frequency-domain "
                             "result is meaningless; use 'railtrack simulate' (nonlinear "
                             "contact) or check --load, --speed and the roughness")
    if worst > load / 3:
        warn(args, f"{what} (more than a third): contact loss is likely at its peaks, which "
                   "the linear model ignores")


def profile_lines(doc):
    """``equilibrium --profile N`` as text: a table ``x[m] w[m]``, one row per point."""
    return "\n".join([f"{'x[m]':>13s}  {'w[m]':>13s}"] + [
        f"{a:13.6g}  {b:13.6g}" for a, b in zip(doc["x"], doc["w"])])


class Deferred:
    """Ctrl-C while a track FMU is live: noted by the handler, acted on in the master loop
    between steps (:meth:`progress`) or on leaving, as a ``KeyboardInterrupt`` that ``main``
    reports as ``railtrack: interrupted`` (exit 130). Raised inside the PythonFMU's slave
    code it made the FMU report fatal, and the process then often segfaulted.
    ``forward`` (optional) is the progress bar's update."""

    def __init__(self, forward=None):
        self.forward, self.hit, self._old = forward, False, None

    def __enter__(self):
        import signal
        import threading
        if interrupts.pending():  # an earlier Ctrl-C that a library swallowed
            raise KeyboardInterrupt
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._note)
        return self

    def _note(self, signum, frame):
        self.hit = True
        interrupts.note()

    def progress(self, k):
        if self.forward is not None:
            self.forward(k)
        if self.hit:
            raise KeyboardInterrupt

    def __exit__(self, exc_type, exc, tb):
        import signal
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        if self.hit and exc_type is None:
            raise KeyboardInterrupt


def levels_cover(args, psd, speed, band):
    """A levels table against the wavelengths ``speed / f`` of the frequencies ``band`` (Hz)
    a command uses: none covered is refused (e.g. millimetres typed as metres), a part
    covered is warned (the rest is extrapolated with the end bands' slope)."""
    short, long_ = psd.wavelength_range()
    need = (speed / band[1], speed / band[0])
    where = (f"--roughness-levels {args.roughness_levels} covers wavelengths {short:.4g} to "
             f"{long_:.4g} m; at {speed * 3.6:.4g} km/h the bands {band[0]:g} to {band[1]:g} Hz "
             f"need {need[0]:.4g} to {need[1]:.4g} m")
    if long_ <= need[0] or short >= need[1]:
        raise ParameterError(f"{where}: none of them is covered (wavelengths in mm typed as "
                             "m?)")
    if short > need[0] * 1.0001 or long_ < need[1] / 1.0001:
        warn(args, f"{where}: the rest is extrapolated with the end bands' slope")


def refuse_unused(args):
    """Coupling options that would change nothing, refused up front (README, "Failure
    behaviour"): ``--tolerance`` only chooses the step when ``--step`` is left out."""
    if args.step is not None and args.tolerance is not None:
        raise ParameterError(f"--tolerance {args.tolerance:g} chooses the step only when --step "
                             f"is left out; with --step {args.step:g} it changes nothing: drop "
                             "one of them")


def checked_duration(args, n, ramp):
    """``--duration`` against the steps run: shorter than the fade-in ``ramp`` is refused;
    not a whole number of steps is rounded to ``n`` steps and said so (stderr)."""
    if ramp > args.duration:
        why = (f"--duration {args.duration:g} s is shorter than the fade-in --ramp {ramp:g} s"
               + ("" if args.ramp is not None else " (the default for this roughness)")
               + ": the roughness never reaches full amplitude")
        if args.ramp is not None:
            raise ParameterError(f"{why}; lengthen the run or give a shorter --ramp")
        log(f"warning: {why} (give --ramp to change the fade-in)")
    run = n * args.step
    if abs(run - args.duration) > 1e-9 * args.duration:
        log(f"--duration {args.duration:g} s is not a whole number of --step {args.step:g} s: "
            f"running {n} steps, {run:.12g} s")


def check_fmu_outputs(out, names=None, identity=None):
    """The FMU files a build into ``out`` replaces (default ``RailTrack.fmu``,
    ``RailTrackNative.fmu``, ``RailTrackNative3.fmu``, known by ``identity``: their model
    identifier) must be FMUs railtrack built: checked before the work, a user's file is
    never replaced."""
    if names is None:
        from ..fmu.build import FMU_NAME
        from ..fmu.native import NATIVE2_NAME, NATIVE3_NAME
        from ..timedomain.cosim import fmu_identity as identity
        names = (FMU_NAME, f"{NATIVE2_NAME}.fmu", f"{NATIVE3_NAME}.fmu")
    for name in names:
        path = Path(out) / name
        if path.exists() or path.is_symlink():
            check_file(path, "--out", lambda f: identity(f) is not None, "an FMU")
