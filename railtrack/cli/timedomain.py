"""The time-domain commands: ``simulate``, ``compare`` and ``demo`` (one wheel on the
continuous foundation; ``--support discrete`` is routed to :mod:`railtrack.cli.rolling`,
several wheels by the parser to :mod:`railtrack.cli.wheels`)."""
import json

import numpy as np

from ..errors import ParameterError, RailtrackError, positive
from ..outputs import (MARKER, check_file, check_folder, is_marked_json, is_railtrack_png,
                       marked, write_atomic)
from .checks import (Deferred, add_missing, check_fmu_outputs, check_rail_deflection,
                     checked_duration, provenance, provenance_line, refuse_unused, warn,
                     warnings_of)
from . import loads
from .common import checked_seed, params_of, progress_bar, roughness_psd, run_steps, speed_of
from .output import emit, log
from .runs import emit_run, ramp_of, report_chosen_step, roughness_of, simulate_out

__all__ = ["cmd_simulate", "cmd_compare", "cmd_demo"]


def cmd_simulate(args):
    if getattr(args, "support", "continuous") == "discrete" or getattr(args, "beam", None):
        from .rolling import simulate as rolling
        return rolling(args, emit)
    if getattr(args, "roughness", None) == "none":
        raise ParameterError("--roughness none (a smooth rail) needs --support discrete: on "
                             "the continuous foundation nothing excites the wheel")
    from ..timedomain.cosim import InProcessTrack, check_step, open_track_fmu, resolve_fmu, served_load, simulate
    p = params_of(args)
    profile, f_c, start = loads.load_follow(args)  # --load-profile, --load-filter-frequency
    load = served_load(p, args.pad, args.load if start is None else start)
    speed = speed_of(args, p)
    out = simulate_out(args)
    refuse_unused(args)
    rough, rmeta, rdoc = roughness_of(args, p, speed, args.step)
    # guard rails before anything is built or run: Nyquist, stability, the chosen step
    args.tolerance = 0.01 if args.tolerance is None else args.tolerance
    args.step, info = check_step(p, args.pad, rough, args.step, args.scheme, args.tolerance,
                                 load)
    report_chosen_step(args, info)
    n = run_steps(args.duration, args.step)
    if args.roughness == "random" and info["step_chosen"]:
        rough, rmeta, rdoc = roughness_of(args, p, speed, args.step)
    if args.output_interval is not None:
        positive("--output-interval", args.output_interval, "s")
    ramp = ramp_of(args)
    checked_duration(args, n, ramp)
    update, close = progress_bar(args, n, "simulate")
    with Deferred(update) as interrupt:  # Ctrl-C between steps, never inside the FMU
        track = InProcessTrack(p, args.pad, load) if args.in_process else \
            open_track_fmu(p, lambda: resolve_fmu(p, args.fmu, log), args.pad,
                           static_load=None if args.load is None and start is None else load,
                           load_filter_frequency=f_c)
        try:
            run = loads.run_with_profile(track, p, rough, profile, args, interrupt.progress,
                                         ramp) if profile is not None else \
                simulate(track, p, rough, args.duration, args.step, args.scheme,
                         interrupt.progress, ramp, args.output_interval, args.tolerance,
                         load=load)
        finally:
            close()
            track.close()
    check_rail_deflection(args, p, args.pad, run)
    cols = run.columns()
    force_note = ("N, at t" if args.scheme == "hermite" else "N (held over [t, t+step])")
    meta = {MARKER: "simulate", "command": "simulate", "pad": args.pad, "load": load,
            "roughness": args.roughness, "speed": speed, "duration": run.meta["duration"],
            "step": args.step, "scheme": args.scheme, "track": "in-process" if args.in_process
            else "FMU", "fmu": None if args.in_process else str(getattr(track, "path", "")),
            "fmu_parameter_digest": getattr(track, "parameter_digest", None),
            "parameter_set": p.source, "parameter_digest": p.digest,
            "columns": {"time": "s", "contact_force": force_note,
                        "wheel_displacement": "m, total (static rail deflection + static "
                                              "contact approach + dynamic), downward",
                        "rail_displacement": "m, total, downward", "roughness": "m",
                        "contact_lost": "0/1 (open since the previous row)",
                        "wheel_velocity": "m/s", "rail_velocity": "m/s"},
            "roughness_source": rdoc, **rmeta, **run.meta, "warnings": warnings_of(args)}
    if f_c or profile is not None:  # the options' keys (absent: today's sidecar)
        meta.update(loads.profile_meta(profile, f_c, run))
        if profile is not None:
            meta["columns"]["wheel_load"] = "N, the profile's static wheel load at t"
    emit_run(args, out, cols, meta, run, info, warnings=warnings_of(args))


def _compare(args, out, fmu=None, plots=True):
    """Run a comparison, write its plots and JSON table into ``out``; returns (cmp, doc)."""
    from ..timedomain.compare import compare_random
    from ..timedomain.cosim import served_load
    from ..plots import plot_comparison, plot_time_series
    p = params_of(args)
    profile, _, start = loads.load_follow(args)  # --load-profile, checked
    # before anything is made (with a profile: its loads, in compare_random)
    load = served_load(p, args.pad, getattr(args, "load", None)) if profile is None else start
    speed = speed_of(args, p)
    checked_seed(args)
    positive("--window", args.window, "s")
    refuse_unused(args)
    if args.step is None and args.tolerance is None:
        args.step = 1e-4
    step = args.step if args.step is not None else 1e-4  # the progress bar's estimate
    n = run_steps(args.window + args.settle, step, "--window + --settle")
    if plots:
        out = _compare_outputs(out, args.pad)
    update, close = progress_bar(args, n, f"compare {args.pad}")
    psd, rdoc = roughness_psd(args, p, speed, (20.0, 1000.0))
    try:
        with Deferred(update) as interrupt:  # Ctrl-C between steps, never inside the FMU
            cmp = compare_random(p, args.pad, None, args.window, args.settle, args.step,
                                 args.seed, args.fmu if fmu is None else fmu,
                                 progress=interrupt.progress, scheme=args.scheme,
                                 tolerance=args.tolerance or 0.01, log=log, speed_ms=speed,
                                 psd=psd, load=None if profile is not None else load,
                                 load_filter_frequency=loads.filter_of(args),
                                 profile=profile)
    finally:
        close()
    if cmp.meta.get("contact_lost"):
        warn(args, "the contact was lost during the run: the linear frequency domain assumes "
                   "a closed contact, so the band differences compare different models")
    curve = cmp.meta.get("static_curve")
    if curve is not None and curve["max_relative_deviation"] is None:
        warn(args, f"rail level along the load profile {curve['note']}")
    if not plots:
        return cmp, add_missing(cmp.to_dict(), provenance(args, p, load))
    load = cmp.meta["load"]  # under a profile: its mean over the window
    extra = (f"wheel load {load / 1e3:.4g} kN" + (" (the profile's mean)" if profile else "")
             + f"; roughness {rdoc['name']}")
    files = [plot_comparison(cmp, out / f"compare_{args.pad}.png", extra),
             plot_time_series(cmp.run, out / f"time_series_{args.pad}.png", t_start=args.settle,
                              caption=f"{args.pad} pad; {speed * 3.6:.0f} km/h; {extra}; "
                                      "causal damping (fitted model)")]
    doc = cmp.to_dict()
    doc["roughness_source"] = rdoc
    doc["files"] = [str(f) for f in files]
    doc = add_missing(doc, provenance(args, p, load, damping="causal (fitted model; frequency "
                                      "domain also hysteretic)"))
    write_atomic(out / f"compare_{args.pad}.json",
                  lambda t: t.write_text(json.dumps(marked("compare", doc), indent=1)))
    return cmp, doc


def _compare_outputs(out, pad):
    """The output folder of a comparison, created, its files checked (before the run)."""
    out = check_folder(out, "--out")
    for name in (f"compare_{pad}.png", f"time_series_{pad}.png"):
        check_file(out / name, "--out", is_railtrack_png, "a PNG")
    check_file(out / f"compare_{pad}.json", "--out", lambda f: is_marked_json(
        f, "compare", lambda d: "max_abs_difference_db_31_5_630" in d), "a comparison")
    return out


def cmd_compare(args):
    if getattr(args, "support", "continuous") == "discrete" or getattr(args, "beam", None):
        from .rolling import compare as rolling
        return rolling(args, emit)
    cmp, doc = _compare(args, args.out or "results")
    curve = doc.get("static_curve")  # under --load-profile
    if curve is not None and curve["max_relative_deviation"] is None:
        curve = None
    emit(args, doc, cmp.table() + f"\nmax |time - frequency domain| (31.5-630 Hz): "
         f"{cmp.max_abs_db():.3f} dB" + ("" if curve is None else
                                         f" (frequency domain at the profile's mean load "
                                         f"{doc['load']:.6g} N)\nrail level against "
                                         f"equilibrium at the quasi-static load: largest "
                                         f"{curve['max_relative_deviation']:.3%} "
                                         f"(t = {curve['from_time']:.3g} to {curve['to_time']:.3g} s)")
         + f"\nwrote {', '.join(doc['files'])}")


def _kinds_for_demo(args, folder):
    """FMUs the demo runs: ``{kind: path}``, the PythonFMU always, the native one when this
    build has it (``--fmu PATH`` adds that file)."""
    from ..fmu import build as fmu_module
    from ..timedomain.cosim import ensure_fmu
    kinds = {"python": fmu_module.build_fmu(folder, args.params)}
    try:
        build_fmus = fmu_module.build_fmus
    except AttributeError:
        log("native FMUs not available in this build: only the PythonFMU is run")
    else:
        try:
            kinds["native"] = build_fmus(folder, args.params, kinds=("native",))["native"]
        except RailtrackError as exc:
            log(f"native FMU not built: {exc}")
    if args.fmu not in (None, "python", "native"):
        kinds[str(args.fmu)] = ensure_fmu(params_of(args), args.fmu, log)
    return kinds


def cmd_demo(args):
    import time as _time
    from pathlib import Path
    from ..plots import plot_pad_ratios
    t0 = _time.perf_counter()
    if args.tolerance is not None:
        raise ParameterError(f"--tolerance {args.tolerance:g} changes nothing in demo: it runs "
                             "--step 1e-4 unless --step is given; drop it")
    out = _compare_outputs(args.out, "medium")
    check_file(out / "pad_ratios.png", "--out", is_railtrack_png, "a PNG")
    report = check_file(out / "report.md", "--out", lambda f: f.read_text(
        errors="replace").startswith("# railtrack demo"), "a demo report")
    p = params_of(args)
    check_fmu_outputs(out / "fmu")
    log(f"building the FMUs into {out / 'fmu'}")
    kinds = _kinds_for_demo(args, out / "fmu")
    main_kind = args.fmu or "python"
    if main_kind not in kinds:
        raise RailtrackError("native FMUs not available in this build")
    args.pad, args.speed = "medium", 160.0
    args.window, args.settle, args.seed = 4.0, 0.5, 0
    args.step = 1e-4 if args.step is None else args.step
    cmp, doc = _compare(args, out, fmu=str(kinds[main_kind]))
    per_step = {main_kind: cmp.run.wall_time / cmp.run.meta["steps"]}
    agreement = {}
    for kind, path in kinds.items():
        if kind == main_kind:
            continue
        log(f"the same run through the {kind} FMU")
        other, _ = _compare(args, out, fmu=str(path), plots=False)
        per_step[kind] = other.run.wall_time / other.run.meta["steps"]
        dyn = np.abs(cmp.run.contact_force - p.load).max()
        agreement[kind] = float(np.abs(other.run.contact_force - cmp.run.contact_force).max()
                                / dyn)
    ratio_png = plot_pad_ratios(p, out / "pad_ratios.png")
    worst = cmp.max_abs_db()
    cost = ", ".join(f"{k}: {v * 1e6:.1f} us/step" for k, v in per_step.items())
    agree = "; ".join(f"{k} FMU vs {main_kind}: max |dF| = {v:.2e} of the peak dynamic force"
                      for k, v in agreement.items()) or "only one FMU kind in this build"
    lines = [
        "# railtrack demo", "",
        f"Medium pad, {cmp.meta['speed'] * 3.6:.0f} km/h, random roughness "
        f"({cmp.meta['harmonics']} harmonics, seed {cmp.meta['seed']}), step "
        f"{cmp.meta['step']} s ({cmp.meta['scheme']} coupling), {cmp.meta['window']} s "
        f"analysed after {cmp.meta['settle']} s.",
        f"Track: {Path(kinds[main_kind]).name} (state-space fit of the causal receptance) "
        "through fmpy; rigid wheel, nonlinear Hertz contact.", "",
        f"Largest band difference time domain vs frequency domain (causal), 31.5-630 Hz: "
        f"**{worst:.3f} dB** (check: <= 1 dB: {'pass' if worst <= 1 else 'FAIL'}).",
        f"Stepping loop: {cmp.run.wall_time:.1f} s wall for {cmp.run.meta['duration']:.1f} s "
        f"simulated (real-time factor {cmp.run.meta['duration'] / cmp.run.wall_time:.2f}).",
        f"Cost per step (FMI calls and master): {cost}. Agreement: {agree}.", "",
        "```", cmp.table(), "```", "",
        "Plots: compare_medium.png (band spectra), time_series_medium.png, pad_ratios.png.",
        "", f"Computed with: {provenance_line(doc)}; parameter file {doc['parameter_set']}; "
        f"FMU {kinds[main_kind]} (parameter digest "
        f"{str(cmp.meta.get('fmu_parameter_digest'))[:12]}); contact lost: "
        f"{'yes' if cmp.meta.get('contact_lost') else 'no'}.",
    ] + [f"Warning: {w}" for w in warnings_of(args)]
    write_atomic(report, lambda t: t.write_text("\n".join(lines) + "\n"))
    summary = {"report": str(report), "max_abs_difference_db": worst,
               "files": [str(report), str(ratio_png)] + doc["files"],
               "total_time": _time.perf_counter() - t0,
               "step": cmp.meta["step"], "scheme": cmp.meta["scheme"],
               "seconds_per_step": per_step, "fmu_agreement": agreement}
    summary = add_missing(summary, {k: doc[k] for k in (
        "parameter_set", "parameter_set_name", "parameter_digest", "load", "speed", "pad",
        "damping", "roughness_source", "fmu", "fmu_parameter_digest", "contact_lost")})
    summary["warnings"] = warnings_of(args)
    emit(args, summary, "\n".join(lines[:9]) + f"\nreport: {report}")
    return 0 if worst <= 1 else 1
