"""Command line of the wheel rolling over the sleepers (docs/model.md section 12):
``build-fmu --support discrete [--beam B]``, ``simulate --support discrete`` and
``compare --support discrete``. The caller passes its output helper ``emit``."""
import json

from ..errors import ParameterError, require
from ..outputs import MARKER, check_file, check_folder, is_marked_json, marked, write_atomic
from .common import checked_seed, params_of, progress_bar, roughness_psd, run_steps, speed_of
from .output import log
from .runs import emit_run, ramp_of, report_chosen_step, roughness_of, simulate_out

__all__ = ["build_bay", "simulate", "compare"]


def _beam(args):
    require(args.support == "discrete", f"--beam {args.beam} needs --support discrete")
    return args.beam or "euler-bernoulli"


def build_bay(args, emit):
    """``build-fmu --support discrete``: the three bay FMUs."""
    from .checks import check_fmu_outputs
    from ..fmu.bay import BAY2_NAME, BAY3_NAME, BAY_PY_NAME, build_bay_fmus, bay_fmu_identity, \
        default_bay_out
    beam = _beam(args)
    require(not getattr(args, "model_exchange_load_filter", False), "--model-exchange-load-"
            "filter is for the continuous foundation's FMUs (the bay FMU has no load-following "
            "model)")
    check_fmu_outputs(args.out or default_bay_out(beam),
                      [f"{n}.fmu" for n in (BAY_PY_NAME, BAY2_NAME, BAY3_NAME)], bay_fmu_identity)
    built = build_bay_fmus(args.out, args.params, beam)
    emit(args, {k: str(v) for k, v in built.items()}, "\n".join(map(str, built.values())))


def _setup(args):
    """Parameters, beam, speed (m/s), bay fits and the FMU path of a rolling run."""
    from ..fmu.bay import ensure_bay_fmu
    from ..statespace.bayfiles import bay_fits_of, read_bay_fits
    p = params_of(args)
    beam = _beam(args)
    if getattr(args, "load", None) is not None and args.load != p.load:
        raise ParameterError(f"--load {args.load:g} N: the bay fits are made at the parameter "
                             f"set's load {p.load:g} N only (--support discrete)")
    require(not getattr(args, "in_process", False), "--in-process is not available with "
            "--support discrete (the rolling track is the bay FMU)")
    require(not getattr(args, "load_profile", None) and not getattr(
        args, "load_filter_frequency", None), "--load-profile and --load-filter-frequency "
        "are for the continuous foundation (the bay FMU has no load-following model)")
    require(getattr(args, "bay_position", 0.0) in (None, 0.0), "--bay-position: a rolling "
            "wheel starts above a sleeper; its position is V t")
    speed = speed_of(args, p)
    fits = bay_fits_of(read_bay_fits(p, args.pad, beam))
    return p, beam, speed, fits, lambda: ensure_bay_fmu(p, beam, args.fmu, log)


def simulate(args, emit):
    """``simulate --support discrete``: the wheel rolls at ``--speed`` (wheel_position = V t)."""
    from ..timedomain.rolling import NoRoughness, RollingTrackFMU, rolling_step, \
        simulate_rolling
    p, beam, speed, fits, fmu = _setup(args)
    out = simulate_out(args)
    if args.roughness == "none":
        rough, rmeta, rdoc = NoRoughness(), {}, {"name": "none", "model": "smooth rail, r = 0"}
    else:
        rough, rmeta, rdoc = roughness_of(args, p, speed, args.step)
    args.tolerance = 0.01 if args.tolerance is None else args.tolerance
    args.step, info = rolling_step(fits, p, speed, args.step, args.scheme, args.tolerance,
                                   rough)
    report_chosen_step(args, info)
    n = run_steps(args.duration, args.step)
    if args.roughness == "random" and info["step_chosen"]:
        rough, rmeta, rdoc = roughness_of(args, p, speed, args.step)
    ramp = ramp_of(args)
    path = fmu()
    track = RollingTrackFMU(path, args.pad, speed)
    update, close = progress_bar(args, n, "simulate")
    try:
        run = simulate_rolling(track, p, fits, rough, args.duration, speed, args.step,
                               args.scheme, update, ramp, args.output_interval,
                               args.tolerance, guard=False)
    finally:
        close()
        track.close()
    run.meta.update({k: v for k, v in info.items() if k != "tolerance"})
    cols = run.columns()
    force_note = ("N, at t" if args.scheme == "hermite" else "N (held over [t, t+step])")
    meta = {MARKER: "simulate", "command": "simulate", "support": "discrete", "beam": beam,
            "pad": args.pad, "load": p.load, "roughness": args.roughness, "speed": speed,
            "duration": run.meta["duration"], "step": args.step, "scheme": args.scheme,
            "track": "FMU", "fmu": str(path), "parameter_set": p.source,
            "parameter_digest": p.digest, "wheel_position": "V t (m), 0 above a sleeper",
            "columns": {"time": "s", "contact_force": force_note,
                        "wheel_displacement": "m, total (static rail deflection above a "
                                              "sleeper + static contact approach + dynamic), "
                                              "downward",
                        "rail_displacement": "m, total under the wheel (w0 at its place in "
                                             "the bay + the moving static load + dynamic), "
                                             "downward",
                        "roughness": "m", "contact_lost": "0/1 (open since the previous row)",
                        "wheel_velocity": "m/s", "rail_velocity": "m/s"},
            "roughness_source": rdoc, **rmeta, **run.meta}
    emit_run(args, out, cols, meta, run, info,
             passing_frequency=info["passing_frequency"],
             passing_harmonics_resolved=info["passing_harmonics_resolved"],
             floquet_max=info["floquet_max"])
    log(f"sleeper passing {info['passing_frequency']:.4g} Hz; the step resolves "
        f"{info['passing_harmonics_resolved']} harmonics (1 % up to "
        f"{info['useful_band']:.4g} Hz); largest Floquet multiplier over a bay "
        f"{info['floquet_max']:.4g}")


def compare(args, emit):
    """``compare --support discrete``: bands to 2.5 kHz, the parametric part apart."""
    from pathlib import Path
    from ..timedomain.rolling_compare import compare_rolling
    p, beam, speed, fits, fmu = _setup(args)
    checked_seed(args)
    psd, rdoc = roughness_psd(args, p)
    out = check_folder(args.out or "results", "--out")
    target = out / f"compare_discrete_{args.pad}_{beam}.json"
    check_file(target, "--out", lambda f: is_marked_json(f, "compare discrete"),
               "a discrete comparison")
    doc = compare_rolling(p, fits, fmu(), args.pad, beam, speed, args.window, args.settle,
                          args.step, args.seed, psd, args.scheme, args.tolerance or 0.01,
                          log=log)
    doc["roughness_source"] = rdoc
    doc["files"] = [str(target)]
    write_atomic(Path(target), lambda t: t.write_text(json.dumps(marked("compare discrete",
                                                                         doc), indent=1)))
    q = "contact_force_rms"
    rows = [f"{'band Hz':>8s} {'total N':>10s} {'parametric':>10s} {'roughness':>10s} "
            f"{'bay-avg FD':>10s}"]
    ref = doc["frequency_domain_bay_averaged"]
    for i, c in enumerate(doc["band_nominal"]):
        fd = f"{ref[q][i]:10.3e}" if ref else f"{'-':>10s}"
        rows.append(f"{c:8g} {doc['time_domain'][q][i]:10.3e} {doc['parametric'][q][i]:10.3e} "
                    f"{doc['roughness_part'][q][i]:10.3e} {fd}")
    rows.append(f"sleeper passing {doc['passing_frequency']:.4g} Hz; wrote {target}")
    if ref is None:
        rows.append(doc["note"])
    emit(args, doc, "\n".join(rows))
