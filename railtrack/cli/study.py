"""``study``: the Monte Carlo over the pad tolerance band (frequency domain) on Dask,
appended to a CSV table and resumable (:mod:`railtrack.study`)."""
import json

import numpy as np

from ..errors import integer
from ..outputs import check_file, is_marked_json, is_railtrack_png, marked, write_atomic
from .checks import add_missing, provenance
from .common import checked_seed, params_of, progress_bar, roughness_psd, speed_of
from .output import emit, log

__all__ = ["cmd_study"]


def cmd_study(args):
    import os
    from pathlib import Path
    from ..plots import plot_study
    from ..frequency.spectra import QUANTITIES
    from ..study import (MAX_SAMPLES, MAX_WORKERS, StudySettings, check_load_range,
                        check_outputs, check_workers, results_digest, run_study, summarise)
    integer("--samples", args.samples, 1, MAX_SAMPLES, "the table is read whole on resume")
    checked_seed(args)
    if args.workers is not None:
        check_workers(args.workers)
    p = params_of(args)
    speed = speed_of(args, p)
    workers = args.workers if args.workers is not None else min(os.cpu_count() or 1,
                                                                MAX_WORKERS)
    out = Path(args.out)
    runs = [(args.width, out)]
    if args.tradeoff:
        runs += [(w, out.with_name(f"{out.stem}_w{w:.2f}.csv")) for w in (1.0, 0.75, 0.5, 0.25)
                 if w != args.width]
    from ..frequency.roughness import spec_of
    psd, rdoc = roughness_psd(args, p, speed, (10.0, 1000.0))
    # the default stays None so that tables made before the roughness options still resume
    rspec = None if rdoc["name"] == "parameter-set" else spec_of(psd)
    settings_of = {w: StudySettings(args.seed, w, args.damping, speed_ms=speed, roughness=rspec,
                                    load_range=args.load_range) for w, _ in runs}
    for w, path in runs:  # every output (and the load range of every band) before any sample
        check_outputs(path)
        check_load_range(p, settings_of[w])
    check_file(out.with_suffix(".summary.json"), "--out",
               lambda f: is_marked_json(f, "study-summary", lambda d: "results_digest" in d),
               "a study summary")
    check_file(out.with_suffix(".png"), "--out", is_railtrack_png, "a PNG")
    results = {}
    for width, path in runs:
        settings = settings_of[width]
        bar, close = progress_bar(args, args.samples, f"study width {width:.0%}")
        try:
            run = run_study(
                p, args.samples, path, settings, workers=workers, scheduler=args.scheduler,
                serial=args.serial, progress=None if bar is None else (lambda d, n: bar(d)))
        finally:
            close()
        if run.rejected:
            log(f"study: {run.rejected} line(s) of {path} could not be trusted (cut, garbled, "
                "duplicated or of other settings) and were dropped; samples missing after that "
                "are computed")
        results[width] = (*run, path, run.rejected)
    rows, computed, reused, _, rejected = results[args.width]
    summary = summarise(rows)
    tradeoff = {w: summarise(r[0]) for w, r in results.items()} if args.tradeoff else None
    lr = settings_of[args.width].load_range
    load_text = (f"wheel load {p.load / 1e3:.0f} kN" if lr is None else
                 f"wheel load {lr[0] / 1e3:.3g}-{lr[1] / 1e3:.3g} kN (uniform)")
    png = plot_study(summary, out.with_suffix(".png"), tradeoff, caption=(
        f"{args.samples} pads, band width {args.width:.0%}; {args.damping} damping; "
        f"{speed * 3.6:.0f} km/h; {load_text}; roughness {rdoc['name']}"))
    doc = {"samples": args.samples, "computed": computed, "reused": reused,
           "rejected": rejected,
           "results_digest": results_digest(rows, args.samples), "out": str(out),
           "plot": str(png), "width": args.width, "seed": args.seed, "damping": args.damping,
           "engine": "serial" if args.serial else (args.scheduler or f"LocalCluster({workers})"),
           "load_range": None if lr is None else list(lr),
           "roughness_source": rdoc,
           "summary": {k: np.asarray(v).tolist() for k, v in summary.items()}}
    doc = add_missing(doc, provenance(args, p, speed=speed, speed_kmh=speed * 3.6,
                                      pad="sampled over the soft-stiff tolerance band"))
    if lr is not None:  # the load is drawn per sample (load_range)
        doc["load"] = None
    if tradeoff:
        doc["tradeoff"] = {}
        for w, sm in sorted(tradeoff.items(), reverse=True):
            doc["tradeoff"][f"{w:.2f}"] = {
                q: {"spread_db": np.asarray(sm[f"{q}_spread_db"]).tolist(),
                    "spread_ratio_to_full": (np.asarray(sm[f"{q}_spread_db"]) /
                                             np.asarray(tradeoff[1.0][f"{q}_spread_db"])).tolist()}
                for q in QUANTITIES}
    write_atomic(out.with_suffix(".summary.json"),
                  lambda t: t.write_text(json.dumps(marked("study-summary", doc), indent=1)))
    brief = {k: doc[k] for k in ("samples", "computed", "reused", "rejected", "results_digest",
                                 "out",
                                 "plot", "width", "seed", "damping", "engine", "load_range")}
    brief["roughness"] = rdoc["name"]
    emit(args, {**brief, "summary_file": str(out.with_suffix(".summary.json"))},
         "\n".join(f"{k}: {v}" for k, v in {**brief, "load_range": load_text}.items()))
