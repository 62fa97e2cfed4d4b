"""What the time-domain runs (``simulate`` on one wheel, several wheels, the rolling wheel)
share: the roughness source and its description (:func:`roughness_of`), the step chosen
when ``--step`` is left out (:func:`report_chosen_step`), and the CSV table with its JSON
sidecar (:func:`emit_run`, :func:`is_sidecar`)."""
import json

import numpy as np

from ..errors import ParameterError, positive, require
from ..outputs import check_file, is_marked_json, write_atomic
from .checks import MAX_ROUGHNESS
from .common import checked_seed, roughness_psd
from .output import emit, log

__all__ = ["is_sidecar", "simulate_out", "roughness_of", "ramp_of", "report_chosen_step",
           "emit_run"]


def is_sidecar(path):
    return is_marked_json(path, "simulate")


def simulate_out(args):
    """``--out`` of ``simulate``: a ``.csv`` path; it and its ``.json`` sidecar may replace
    only an earlier simulate's (recognised by the sidecar's marker), checked before the run."""
    from pathlib import Path
    out = Path(args.out)
    if out.suffix != ".csv":
        raise ParameterError(f"--out must name a .csv file, got {args.out}")
    check_file(out, "--out", lambda c: is_sidecar(c.with_suffix(".json")), "a simulate table")
    check_file(out.with_suffix(".json"), "--out", is_sidecar, "a simulate sidecar")
    return out


def ramp_of(args):
    """The roughness fade-in (s): ``--ramp``, else 0.05 s for random and profile roughness
    (0 for the others); refused unless finite and >= 0."""
    ramp = args.ramp if args.ramp is not None else (
        0.05 if args.roughness in ("random", "profile") else 0.0)
    if not (np.isfinite(ramp) and ramp >= 0):
        raise ParameterError(f"--ramp must be finite and >= 0 s, got {args.ramp}")
    return ramp


def roughness_of(args, p, speed, step=None):
    """Roughness source of ``simulate`` and its ``roughness_source`` description; random
    roughness is periodic over the simulated time on the step grid (``step``, when known)."""
    from ..timedomain.excitation import (PROFILE_F_TOP, Defect, harmonic_roughness, profile_roughness,
                             random_roughness, wheel_flat_depth)
    from ..frequency.roughness import read_profile_csv
    if args.roughness_profile is not None:
        if args.roughness not in (None, "profile"):
            raise ParameterError(f"--roughness-profile goes with --roughness profile (or no "
                                 f"--roughness), not --roughness {args.roughness}")
        args.roughness = "profile"
    if args.roughness is None:
        raise ParameterError("the following arguments are required: --roughness (harmonic, "
                             "random, defect or profile with --roughness-profile FILE)")
    if args.roughness != "random" and (args.roughness_spectrum or args.roughness_levels):
        raise ParameterError("--roughness-spectrum and --roughness-levels set the PSD of "
                             f"--roughness random, not of --roughness {args.roughness}")
    for option, used_by in (("amplitude", "harmonic"), ("frequency", "harmonic"),
                            ("wavelength", "harmonic"), ("depth", "defect"),
                            ("seed", "random"), ("defect", "defect"), ("length", "defect")):
        if getattr(args, option, None) is not None and args.roughness != used_by:
            raise ParameterError(f"--{option} applies to --roughness {used_by} only; "
                                 f"drop it for --roughness {args.roughness}")
    # their defaults, once it is known that they were not given for another kind
    args.seed = 0 if args.seed is None else args.seed
    if args.roughness == "defect":  # not for the others: a second call checks them again
        args.defect = "flat" if args.defect is None else args.defect
        args.length = 0.05 if args.length is None else args.length
    if args.roughness == "profile":
        if args.roughness_profile is None:
            raise ParameterError("--roughness profile needs --roughness-profile FILE.csv "
                                 "(columns x_m, r_m)")
        x, r = read_profile_csv(args.roughness_profile)
        # --step left out: the profile must resolve the model's band (PROFILE_F_TOP)
        rough = profile_roughness(x, r, speed, args.duration,
                                  step if step is not None else 0.5 / PROFILE_F_TOP,
                                  f"--roughness-profile {args.roughness_profile}")
        dx = np.diff(x)
        return rough, {"profile_rows": int(x.size)}, {
            "name": "profile", "source": str(args.roughness_profile),
            "model": "measured profile r(x), cubic spline between samples, r(t) = r(x0 + V t)",
            "x_range_m": [float(x[0]), float(x[-1])],
            "spacing_m": [float(dx.min()), float(dx.max())],
            "rms_m": float(np.sqrt(np.mean((r - r.mean()) ** 2)))}
    if args.roughness == "harmonic":
        if (args.frequency is None) == (args.wavelength is None):
            raise ParameterError("harmonic roughness needs exactly one of --frequency HZ "
                                 "or --wavelength M")
        f = args.frequency if args.frequency is not None else \
            speed / positive("--wavelength", args.wavelength, "m")
        a = 1e-6 if args.amplitude is None else args.amplitude
        require(abs(a) <= MAX_ROUGHNESS, f"--amplitude must be at most {MAX_ROUGHNESS:g} m "
                f"(10 mm; metres, not millimetres), got {a:g}")
        return harmonic_roughness(a, f), {"amplitude": a, "frequency": f}, {
            "name": "harmonic", "model": "r = a sin(2 pi f t)", "amplitude_m": a,
            "frequency_hz": f, "wavelength_m": speed / f}
    if args.roughness == "random":
        duration = positive("--duration", args.duration, "s")
        period = duration if step is None else max(round(duration / step), 1) * step
        psd, rdoc = roughness_psd(args, p, speed, (20.0, 1000.0))
        r = random_roughness(psd, speed, period, 20.0, 1000.0, checked_seed(args))
        return r, {"harmonics": int(r.f.size), "band_hz": [20.0, 1000.0], "seed": args.seed}, rdoc
    length = positive("--length", args.length, "m")
    require(args.depth is None or abs(args.depth) <= MAX_ROUGHNESS, f"--depth must be at most "
            f"{MAX_ROUGHNESS:g} m (10 mm; metres, not millimetres), got {args.depth}")
    depth = args.depth if args.depth is not None else (
        wheel_flat_depth(length, p.wheel_radius) if args.defect == "flat" else 2e-4)
    return Defect(args.defect, depth, length, speed, wheel_radius=p.wheel_radius), \
        {"defect": args.defect, "depth": depth, "length": length}, {
            "name": args.defect,
            "model": "cosine-shaped dip, r = -depth (1 - cos(2 pi s/length))/2",
            "depth_m": depth, "length_m": length}


def report_chosen_step(args, info):
    """Tell the user (stderr) which step was chosen when ``--step`` was left out."""
    if info["step_chosen"]:
        err = info["predicted_error"]
        log(f"--step {args.step:g} s chosen: the largest R10 step for which the {args.scheme} "
            f"scheme holds --tolerance {info['tolerance']:g} at {info['top_frequency']:.6g} Hz"
            + (f" (predicted {err:.2g})" if err is not None else ""))


def emit_run(args, out, cols, meta, run, info, **extra):
    """Write a simulate table and its sidecar atomically, then print the summary
    (``extra`` keys added)."""
    from ..timedomain.compiled import write_csv  # numpy.savetxt's bytes, formatted in C
    data = np.column_stack([cols[k] for k in cols])
    write_atomic(out, lambda t: write_csv(t, data, ",".join(cols)),
                  (out.with_suffix(".json"), lambda t: t.write_text(json.dumps(meta, indent=1))))
    summary = {"duration": run.meta["duration"], "steps": run.meta["steps"],
               "wall_time": run.wall_time, "max_contact_force": run.meta["max_contact_force"],
               "min_contact_force": run.meta["min_contact_force"],
               "contact_lost": bool(run.meta["contact_lost"]), "out": str(out),
               "metadata": str(out.with_suffix(".json")), "step": args.step,
               "step_chosen": info["step_chosen"], "scheme": args.scheme,
               "predicted_error": info["predicted_error"],
               "spectral_radius": info["spectral_radius"], "rows": int(data.shape[0]),
               "output_interval": run.meta["output_interval"], **extra}
    emit(args, summary, "\n".join(f"{k}: {v}" for k, v in summary.items()))
