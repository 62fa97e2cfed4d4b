"""Command line ``railtrack``: a thin layer over the library.

Units are SI (N, m, s, kg); frequencies given to and printed for users are in Hz.
Displacements and forces are positive downward (along the wheel load); harmonic time
dependence is ``exp(+i ω t)``, so a damped passive receptance has ``Im α <= 0``.
With ``--json`` exactly one JSON document goes to stdout; progress and logs go to stderr;
``--csv`` (``receptance``, ``frf``, ``spectrum``) prints a CSV table instead, header
``name[unit]``, one row per frequency or band. Errors: one line on stderr, exit status 2.
A command whose optional packages are missing says which extra to install (exit 2).
"""
import argparse
import importlib.util
import json
import sys

import numpy as np

from . import __version__
from .errors import ParameterError, RailtrackError, integer, positive, require
from .extras import MissingExtraError, missing_extra_message, need
from .outputs import (MARKER, check_file, check_folder, is_marked_json, is_railtrack_png,
                      marked, write_atomic)
from .cli_checks import (MAX_ROUGHNESS, MAX_SPEED_KMH, Deferred, add_missing,  # noqa: F401
                         check_dynamic_force, check_fmu_outputs, check_rail_deflection,
                         checked_duration, levels_cover, profile_lines, provenance,
                         provenance_line, refuse_unused, warn, warnings_of)

CONVENTIONS = (
    "Units: SI (N, m, s, kg), frequencies in Hz. Signs: displacements and forces positive "
    "downward, along the wheel load; roughness positive where it compresses the contact. "
    "Harmonic time dependence exp(+i omega t): a damped receptance has Im <= 0. "
    "Complex arrays in JSON are {\"real\": [...], \"imag\": [...]}.")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        self.exit(2, f"railtrack: error: {message}\n")


def cplx(z):
    """JSON form of a complex array."""
    z = np.asarray(z, dtype=complex)
    return {"real": z.real.tolist(), "imag": z.imag.tolist()}


def emit(args, doc, text=None):
    """Print ``doc`` as JSON with ``--json``, else ``text`` (or an indented JSON dump)."""
    if args.json:
        json.dump(doc, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(text if text is not None else json.dumps(doc, indent=1))


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def table(args, doc, columns, text_columns=None, comment=None):
    """Print a table: CSV with ``--csv``, JSON ``doc`` with ``--json``, else aligned text.

    ``columns`` is a list of ``(name, unit, values)``, each ``values`` of shape (n,); the
    header cells are ``name[unit]`` (no spaces, so that the text table splits on
    whitespace like the CSV on commas). ``text_columns`` (default ``columns``) are the
    columns of the text table. ``comment`` is a ``# ...`` line above the text table only
    (the CSV stays a plain table that loads into a data frame; the JSON carries the same).
    """
    if args.json:
        return emit(args, doc)
    cols = columns if args.csv else (text_columns or columns)
    head = [f"{name}[{unit.replace(' ', '_')}]" for name, unit, _ in cols]
    data = np.column_stack([np.asarray(v, dtype=float) for _, _, v in cols])
    if args.csv:
        lines = [",".join(head)] + [",".join(f"{x:.10g}" for x in row) for row in data]
    else:
        width = [max(len(h), 13) for h in head]
        lines = ["  ".join(h.rjust(w) for h, w in zip(head, width))] + [
            "  ".join(f"{x:{w}.6g}" for x, w in zip(row, width)) for row in data]
        if comment:
            lines.insert(0, f"# {comment}")
    print("\n".join(lines))
MAX_FREQUENCIES = 100_000
"""Largest ``--n``: 0.01 Hz steps over 1 kHz; the JSON of 10⁵ complex values is ~5 MB."""
MAX_PROFILE = 100_000
"""Largest ``equilibrium --profile``: 0.05 mm spacing over 5 m, ~4 MB of JSON."""
MAX_STEPS = 10_000_000
"""Largest number of time steps of a run (duration / step): 8 columns of 10⁷ doubles are
0.6 GB in memory and ~1.5 GB of CSV."""
MAX_SEED = 2 ** 32 - 1
def _seed(args):
    return integer("--seed", args.seed, 0, MAX_SEED)


def _steps(duration, step, what="--duration"):
    """Number of communication steps of a run, bounded by :data:`MAX_STEPS`."""
    n = positive(what, duration, "s") / positive("--step", step, "s")
    require(n <= MAX_STEPS, f"{what} / --step asks for {n:.3g} steps; at most {MAX_STEPS} "
            "(memory and output size): shorten the run or take a longer step")
    return int(round(n))


def _is_sidecar(path):
    return is_marked_json(path, "simulate")


def frequency_grid(args):
    """``--fmin --fmax --n [--log]``: linear (or log) grid, endpoints included, Hz."""
    if not (np.isfinite(args.fmin) and args.fmin > 0):
        raise ParameterError(f"--fmin must be a finite frequency > 0 Hz, got {args.fmin}")
    if not (np.isfinite(args.fmax) and args.fmax >= args.fmin):
        raise ParameterError(f"--fmax must be finite and >= --fmin ({args.fmin} Hz), "
                             f"got {args.fmax}")
    integer("--n", args.n, 1, MAX_FREQUENCIES, "one linear solve per frequency; "
            "split a longer sweep")
    if args.n == 1 and args.fmax != args.fmin:
        raise ParameterError("--n 1 needs --fmin equal to --fmax (one frequency)")
    space = np.geomspace if args.log else np.linspace
    return space(args.fmin, args.fmax, args.n)


def _params(args):
    from .track.parameters import load_parameters
    return load_parameters(args.params)


def _discrete(args):
    """Check ``--support/--beam/--bay-position/--law``; True for ``--support discrete``."""
    from .cli_discrete import check_discrete_options, is_discrete
    check_discrete_options(args)
    return is_discrete(args)


# --- commands ---------------------------------------------------------------------------

def cmd_characteristics(args):
    p = _params(args)
    v = {name: p.variant(name) for name in ("soft", "medium", "stiff")}
    fits = [v[n].pad_fit for n in v] + [v["medium"].ballast_fit]
    doc = [{"name": f.name, "u": f.u.tolist(), "Q": f.Q.tolist(),
            "k_elastic": f.law.k_elastic, "k_rigid": f.law.k_rigid,
            "u_transition": f.law.u_transition, "rms_error": f.rms_error,
            "q_max": f.q_max} for f in fits]
    lines = [f"{'name':8s} {'k_elastic[N/m]':>14s} {'k_rigid[N/m]':>14s} {'u_0[mm]':>8s} "
             f"{'rms[%]':>6s}"]
    lines += [f"{d['name']:8s} {d['k_elastic']:14.6e} {d['k_rigid']:14.6e} "
              f"{d['u_transition'] * 1e3:8.4f} {d['rms_error'] * 100:6.3f}" for d in doc]
    emit(args, doc, "\n".join(lines))


def cmd_equilibrium(args):
    from .track.equilibrium import equilibrium_of
    integer("--profile", args.profile, 0, MAX_PROFILE, "points of the printed w(x)")
    if args.profile:
        positive("--x-max", args.x_max, "m")
    if _discrete(args):
        from .cli_discrete import equilibrium
        return equilibrium(args, _params(args), None, emit)
    p = _params(args)
    eq = equilibrium_of(p, args.pad, args.load)
    law = eq.law
    k1, k2, k3 = law.slopes
    doc = {"pad": args.pad, "load": eq.load, "w0": eq.w0, "l1": eq.l1, "l2": eq.l2,
           "w12": law.w12, "w23": law.w23, "k1": k1, "k2": k2, "k3": k3,
           "zones": [{"k_pad": a, "k_ballast": b} for a, b in eq.zones],
           "n_zones": eq.n_active, "EI": p.EI, "m": p.m, "ms": p.ms, "d": p.d,
           "w_limit": p.variant(args.pad).w_limit, "iterations": eq.iterations}
    if args.profile:
        x = np.linspace(0, args.x_max, args.profile)
        doc["x"], doc["w"] = x.tolist(), eq.displacement(x).tolist()
    text = (f"pad {args.pad}, load {eq.load:.6g} N: w0 = {eq.w0 * 1e3:.4f} mm "
            f"(limit {doc['w_limit'] * 1e3:.4f} mm), l1 = {eq.l1:.4f} m, l2 = {eq.l2:.4f} m, "
            f"zones present: {eq.n_active}")
    if args.profile:  # the text output shows the profile asked for, as the JSON does
        text += "\n" + profile_lines(doc)
    emit(args, doc, text)


def cmd_receptance(args):
    from .frequency.receptance import rail_receptance
    if _discrete(args):
        from .cli_discrete import receptance
        return receptance(args, _params(args), frequency_grid(args), None, emit, table, cplx)
    p = _params(args)
    law = "undamped" if args.undamped else args.damping
    r = rail_receptance(p, args.pad, frequency_grid(args), law, homogeneous=args.homogeneous,
                        load=args.load)
    pd, bd = p.layer_damping(args.pad)
    doc = {"f": r.f.tolist(), "real": r.alpha.real.tolist(), "imag": r.alpha.imag.tolist(),
           "damping": law, "homogeneous": args.homogeneous, "pad": args.pad,
           "eta_pad": 0.0 if args.undamped else pd.eta,
           "eta_ballast": 0.0 if args.undamped else bd.eta,
           "pad_factor": cplx(r.pad_factor), "ballast_factor": cplx(r.ballast_factor)}
    doc = add_missing(doc, provenance(args, p, args.load))
    a = r.alpha
    mag_phase = [("abs", "m/N", np.abs(a)), ("phase", "deg", np.degrees(np.angle(a)))]
    table(args, doc, [("f", "Hz", r.f), ("real", "m/N", a.real), ("imag", "m/N", a.imag)]
          + mag_phase, [("f", "Hz", r.f)] + mag_phase, comment=provenance_line(doc))


def cmd_frf(args):
    from .frequency.interaction import track_frfs
    p = _params(args)
    h = track_frfs(p, args.pad, frequency_grid(args), args.damping, load=args.load)
    doc = {"f": h.f.tolist(), "contact_force": cplx(h.contact_force),
           "wheel_displacement": cplx(h.wheel_displacement),
           "rail_displacement": cplx(h.rail_displacement), "wheel_mass": h.wheel_mass,
           "contact_stiffness": h.contact_stiffness, "eta_contact": h.eta_contact,
           "damping": args.damping, "pad": args.pad}
    doc = add_missing(doc, provenance(args, p, args.load))
    units = {"contact_force": "N/m", "wheel_displacement": "m/m", "rail_displacement": "m/m"}
    csv, text = [("f", "Hz", h.f)], [("f", "Hz", h.f)]
    for key, unit in units.items():
        z = getattr(h, key)
        text += [(f"{key}_abs", unit, np.abs(z))]
        csv += [(f"{key}_real", unit, z.real), (f"{key}_imag", unit, z.imag), text[-1]]
    table(args, doc, csv, text, comment=provenance_line(doc))


def _speed(args, p):
    """``--speed`` (km/h) in m/s; the parameter set's speed when not given."""
    if args.speed is None:
        return p.speed
    positive("--speed", args.speed, "km/h")
    require(args.speed <= MAX_SPEED_KMH, f"--speed must be at most {MAX_SPEED_KMH:g} km/h "
            f"(beyond any train; the model is not meant for more), got {args.speed:g}")
    return args.speed / 3.6


def cmd_spectrum(args):
    from .frequency.spectra import LEVEL_UNITS, UNITS, band_spectra
    p = _params(args)
    speed = _speed(args, p)
    psd, rdoc = _psd(args, p, speed, (10.0, 1000.0))
    s = band_spectra(p, args.pad, args.damping, speed_ms=speed, psd=psd, load=args.load)
    check_dynamic_force(args, s.contact_force_rms, p.load if args.load is None else args.load)
    levels = s.levels()
    names = ("wheel_velocity", "rail_velocity", "contact_force")
    doc = {"band_centre": s.band_centre.tolist(), "band_nominal": s.band_nominal.tolist(),
           "wheel_velocity_rms": s.wheel_velocity_rms.tolist(),
           "rail_velocity_rms": s.rail_velocity_rms.tolist(),
           "contact_force_rms": s.contact_force_rms.tolist(),
           "roughness_rms": s.roughness_rms.tolist(),
           **{k: v.tolist() for k, v in levels.items()},
           "units": {**{f"{n}_rms": UNITS[f"{n}_rms"] for n in names}, "roughness_rms": "m",
                     **LEVEL_UNITS, "band_centre": "Hz", "band_nominal": "Hz", "speed": "m/s"},
           "speed": speed, "speed_kmh": speed * 3.6, "damping": args.damping, "pad": args.pad,
           "roughness_source": rdoc}
    doc = add_missing(doc, provenance(args, p, args.load))
    bands = [("band_nominal", "Hz", s.band_nominal), ("band_centre", "Hz", s.band_centre)]
    table(args, doc, bands + [(f"{n}_rms", UNITS[f"{n}_rms"], getattr(s, f"{n}_rms"))
                              for n in names]
          + [(f"{n}_level", LEVEL_UNITS[f"{n}_level"], levels[f"{n}_level"]) for n in names],
          comment=f"roughness: {rdoc['name']}\n# {provenance_line(doc)}")


def cmd_calibrate(args):
    from .frequency.calibration import calibrate, targets, write_calibration
    from .resources import check_writable
    from .track.parameters import DEFAULT_PARAMS, load_parameters
    # the targets need no causal laws, and --write makes the stored ones stale
    p = load_parameters(args.params, causal=False)
    if args.write:  # the file is rewritten in place: its folder must take the new one
        check_writable(args.params or DEFAULT_PARAMS)
        check_file(args.params or DEFAULT_PARAMS, "--params", lambda _: True)
        values = calibrate(p, progress=log)
        write_calibration(args.params or DEFAULT_PARAMS, values)
        p = load_parameters(args.params, causal=False)
        log("parameter file updated; now run 'railtrack calibrate-causal --write' and "
            "'railtrack fit --all --write'")
    rows = targets(p)
    doc = {"targets": [{"name": t.name, "target": t.target, "reached": t.reached, "ok": t.ok}
                       for t in rows], "all_ok": all(t.ok for t in rows)}
    text = "\n".join(f"{'ok ' if t.ok else 'MISS'} {t.name:40s} target {t.target:24s} "
                     f"reached {t.reached:.6g}" for t in rows)
    emit(args, doc, text)
    return 0 if doc["all_ok"] else 1


def cmd_calibrate_causal(args):
    from .frequency.causal import calibrate_all, check_causal_output, write_causal
    from .resources import check_writable
    from .track.parameters import load_parameters
    # the causal file being replaced may be stale: read the set without it
    p = load_parameters(args.params, causal=False)
    if args.write:
        check_causal_output(p)
        check_writable(p.causal_path, "causal damping file")
    doc = calibrate_all(p, progress=log)
    if args.write:
        write_causal(p.causal_path, doc)
    emit(args, doc, "\n".join(f"{k}: max {v['record']['max_abs_db_25_630']:.2f} dB, rms "
                              f"{v['record']['rms_db_25_630']:.2f} dB (bands 25-630 Hz)"
                              for k, v in doc["variants"].items()))


def cmd_fit(args):
    from .statespace.fits import check_fit_outputs, fit_document, fits_dir, load_fit, make_fit, write_fit
    from .resources import check_writable
    from .track.parameters import PAD_NAMES
    p = _params(args)
    if getattr(args, "load_grid", False):
        raise ParameterError("fit --load-grid is for several wheels (--wheels/--positions); "
                             "one wheel's load grids are written by 'fit --all --write'")
    if not args.all and not args.pad:
        raise ParameterError("fit: give --pad soft|medium|stiff or --all")
    from .cli_discrete import check_discrete_options, fit as fit_discrete, is_discrete
    check_discrete_options(args)
    if is_discrete(args):
        return fit_discrete(args, p, emit, log)
    if args.write:
        check_writable(fits_dir(p), "fit folder")
    pads = PAD_NAMES if args.all else (args.pad,)
    from .errors import StaleFitError
    from .statespace.loadfits import (check_load_fits_outputs, load_fit_document, make_load_fits,
                           read_load_fits, write_load_fits)
    if args.write:
        check_fit_outputs(p, pads)
        if args.all:
            check_load_fits_outputs(p, pads)
    docs, grids = {}, {}
    for pad in pads:
        if args.write or args.refit:
            fit, eq = make_fit(p, pad)
            docs[pad] = fit_document(p, pad, fit, eq)
            if args.write:
                log(f"wrote {write_fit(p, pad, docs[pad])}")
        else:
            docs[pad] = load_fit(p, pad)
        if args.write and args.all:  # the load-grid fits the FMUs need for any load
            grids[pad] = make_load_fits(p, pad, base=docs[pad], progress=log)
            log(f"wrote {write_load_fits(p, pad, grids[pad])}")
        else:
            try:
                grids[pad] = read_load_fits(p, pad)
            except StaleFitError:
                pass  # reported as absent; 'fit --all --write' makes them
    if args.all and args.write:  # the stored multi-wheel fits depend on the same inputs
        from .statespace.fits import bogie_fit_document, make_bogie_fit, stored_bogie_layouts, \
            write_bogie_fit
        for x in stored_bogie_layouts(p):
            bfit, beq = make_bogie_fit(p, x)
            log(f"wrote {write_bogie_fit(p, bogie_fit_document(p, 'medium', bfit, beq))}")
    keys = ("A", "B", "C", "D", "order", "band", "max_rel_error_6_700", "max_rel_error_band",
            "passive", "poles", "passivity_margin", "static_rel_error", "static_deflection",
            "static_load", "parameter_digest")
    out = {k: {key: d[key] for key in keys} for k, d in docs.items()}
    for k, g in grids.items():
        out[k]["load_fits"] = load_fit_document(g)
    text = "\n".join(f"{k}: order {d['order']}, max rel error {d['max_rel_error_6_700'] * 100:.3f} % "
                     f"(6-700 Hz), {d['max_rel_error_band'] * 100:.3f} % (band {d['band']} Hz), "
                     f"passive {d['passive']} (margin {d['passivity_margin']:.3g})"
                     + (f"; load fits: {d['load_fits']['grid_loads']} loads "
                        f"{d['load_fits']['load_min']:.6g}-{d['load_fits']['load_max']:.6g} N, "
                        f"max rel error {d['load_fits']['dense_max_rel_error_6_700'] * 100:.3f} % "
                        f"at {d['load_fits']['dense_loads']} loads" if "load_fits" in d else "")
                     for k, d in out.items())
    emit(args, out[pads[0]] if len(pads) == 1 else out, text)


def _progress_bar(args, total, desc):
    """A tqdm bar on a terminal (stderr), none under --json or when not a TTY."""
    if args.json or not sys.stderr.isatty() or importlib.util.find_spec("tqdm") is None:
        return None, lambda: None  # tqdm is optional (extras fmu, study)
    from tqdm import tqdm
    bar = tqdm(total=total, desc=desc, unit="step", file=sys.stderr, mininterval=0.5)
    state = {"done": 0}

    def update(k):
        bar.update(k - state["done"])
        state["done"] = k

    return update, bar.close


def _psd(args, p, speed=None, band=None):
    """Roughness PSD of ``--roughness-spectrum NAME`` / ``--roughness-levels FILE`` (default:
    the parameter set's), and its JSON description (``roughness_source``). With ``speed``
    (m/s) and ``band`` ``(f_lo, f_hi)`` (Hz) a levels table must cover some of the
    wavelengths ``speed / f`` used (refused otherwise; a partial cover is warned)."""
    from .frequency.roughness import describe, named_spectrum, read_levels_csv
    name = getattr(args, "roughness_spectrum", None)
    levels = getattr(args, "roughness_levels", None)
    if levels is not None:
        psd = read_levels_csv(levels)
        if speed is not None:
            levels_cover(args, psd, speed, band)
    else:
        psd = named_spectrum(name or "parameter-set", p)
    doc = describe(psd)
    if name in (None, "parameter-set") and levels is None:
        doc["source"] = f"[roughness] of the parameter set {p.source}"
    return psd, doc


def _roughness(args, p, speed, step=None):
    """Roughness source of ``simulate`` and its ``roughness_source`` description; random
    roughness is periodic over the simulated time on the step grid (``step``, when known)."""
    from .timedomain.excitation import (PROFILE_F_TOP, Defect, harmonic_roughness, profile_roughness,
                             random_roughness, wheel_flat_depth)
    from .frequency.roughness import read_profile_csv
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
        psd, rdoc = _psd(args, p, speed, (20.0, 1000.0))
        r = random_roughness(psd, speed, period, 20.0, 1000.0, _seed(args))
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


def _chosen_step(args, info):
    """Tell the user (stderr) which step was chosen when ``--step`` was left out."""
    if info["step_chosen"]:
        err = info["predicted_error"]
        log(f"--step {args.step:g} s chosen: the largest R10 step for which the {args.scheme} "
            f"scheme holds --tolerance {info['tolerance']:g} at {info['top_frequency']:.6g} Hz"
            + (f" (predicted {err:.2g})" if err is not None else ""))


def _write_atomic(path, write, *more):
    """:func:`railtrack.outputs.write_atomic` (kept for the commands that call it)."""
    write_atomic(path, write, *more)


def cmd_simulate(args):
    from pathlib import Path
    if getattr(args, "support", "continuous") == "discrete" or getattr(args, "beam", None):
        from .cli_rolling import simulate as rolling
        return rolling(args, emit)
    if getattr(args, "roughness", None) == "none":
        raise ParameterError("--roughness none (a smooth rail) needs --support discrete: on "
                             "the continuous foundation nothing excites the wheel")
    from .timedomain.cosim import InProcessTrack, check_step, open_track_fmu, resolve_fmu, served_load, simulate
    p = _params(args)
    from . import cli_loads
    profile, f_c, start = cli_loads.load_follow(args)  # --load-profile, --load-filter-frequency
    load = served_load(p, args.pad, args.load if start is None else start)
    speed = _speed(args, p)
    out = Path(args.out)
    if out.suffix != ".csv":
        raise ParameterError(f"--out must name a .csv file, got {args.out}")
    # both files replace only an earlier simulate's (recognised by its sidecar's marker)
    check_file(out, "--out", lambda c: _is_sidecar(c.with_suffix(".json")), "a simulate table")
    check_file(out.with_suffix(".json"), "--out", _is_sidecar, "a simulate sidecar")
    refuse_unused(args)
    rough, rmeta, rdoc = _roughness(args, p, speed, args.step)
    # guard rails before anything is built or run: Nyquist, stability, the chosen step
    args.tolerance = 0.01 if args.tolerance is None else args.tolerance
    args.step, info = check_step(p, args.pad, rough, args.step, args.scheme, args.tolerance,
                                 load)
    _chosen_step(args, info)
    n = _steps(args.duration, args.step)
    if args.roughness == "random" and info["step_chosen"]:
        rough, rmeta, rdoc = _roughness(args, p, speed, args.step)
    if args.output_interval is not None:
        positive("--output-interval", args.output_interval, "s")
    ramp = args.ramp if args.ramp is not None else (
        0.05 if args.roughness in ("random", "profile") else 0.0)
    if not (np.isfinite(ramp) and ramp >= 0):
        raise ParameterError(f"--ramp must be finite and >= 0 s, got {args.ramp}")
    checked_duration(args, n, ramp)
    update, close = _progress_bar(args, n, "simulate")
    with Deferred(update) as interrupt:  # Ctrl-C between steps, never inside the FMU
        track = InProcessTrack(p, args.pad, load) if args.in_process else \
            open_track_fmu(p, lambda: resolve_fmu(p, args.fmu, log), args.pad,
                           static_load=None if args.load is None and start is None else load,
                           load_filter_frequency=f_c)
        try:
            run = cli_loads.run_with_profile(track, p, rough, profile, args, interrupt.progress,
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
        meta.update(cli_loads.profile_meta(profile, f_c, run))
        if profile is not None:
            meta["columns"]["wheel_load"] = "N, the profile's static wheel load at t"
    emit_run(args, out, cols, meta, run, info, warnings=warnings_of(args))


def emit_run(args, out, cols, meta, run, info, **extra):
    """Write a simulate table and its sidecar atomically, then print the summary
    (``extra`` keys added)."""
    data = np.column_stack([cols[k] for k in cols])
    _write_atomic(out, lambda t: np.savetxt(t, data, delimiter=",", header=",".join(cols),
                                            comments="", fmt="%.12g"),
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


def _compare(args, out, fmu=None, plots=True):
    """Run a comparison, write its plots and JSON table into ``out``; returns (cmp, doc)."""
    from pathlib import Path
    from . import cli_loads
    from .timedomain.compare import compare_random
    from .timedomain.cosim import served_load
    from .plots import plot_comparison, plot_time_series
    p = _params(args)
    load = served_load(p, args.pad, getattr(args, "load", None))  # before anything is made
    speed = _speed(args, p)
    _seed(args)
    positive("--window", args.window, "s")
    refuse_unused(args)
    if args.step is None and args.tolerance is None:
        args.step = 1e-4
    step = args.step if args.step is not None else 1e-4  # the progress bar's estimate
    n = _steps(args.window + args.settle, step, "--window + --settle")
    if plots:
        out = _compare_outputs(out, args.pad)
    update, close = _progress_bar(args, n, f"compare {args.pad}")
    psd, rdoc = _psd(args, p, speed, (20.0, 1000.0))
    try:
        with Deferred(update) as interrupt:  # Ctrl-C between steps, never inside the FMU
            cmp = compare_random(p, args.pad, None, args.window, args.settle, args.step,
                                 args.seed, args.fmu if fmu is None else fmu,
                                 progress=interrupt.progress, scheme=args.scheme,
                                 tolerance=args.tolerance or 0.01, log=log, speed_ms=speed,
                                 psd=psd, load=load, load_filter_frequency=cli_loads.filter_of(
                                     args))
    finally:
        close()
    if cmp.meta.get("contact_lost"):
        warn(args, "the contact was lost during the run: the linear frequency domain assumes "
                   "a closed contact, so the band differences compare different models")
    if not plots:
        return cmp, add_missing(cmp.to_dict(), provenance(args, p, load))
    extra = f"wheel load {load / 1e3:.4g} kN; roughness {rdoc['name']}"
    files = [plot_comparison(cmp, out / f"compare_{args.pad}.png", extra),
             plot_time_series(cmp.run, out / f"time_series_{args.pad}.png", t_start=args.settle,
                              caption=f"{args.pad} pad; {speed * 3.6:.0f} km/h; {extra}; "
                                      "causal damping (fitted model)")]
    doc = cmp.to_dict()
    doc["roughness_source"] = rdoc
    doc["files"] = [str(f) for f in files]
    doc = add_missing(doc, provenance(args, p, load, damping="causal (fitted model; frequency "
                                      "domain also hysteretic)"))
    _write_atomic(out / f"compare_{args.pad}.json",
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
        from .cli_rolling import compare as rolling
        return rolling(args, emit)
    cmp, doc = _compare(args, args.out or "results")
    emit(args, doc, cmp.table() + f"\nmax |time - frequency domain| (31.5-630 Hz): "
         f"{cmp.max_abs_db():.3f} dB\nwrote {', '.join(doc['files'])}")


def _kinds_for_demo(args, folder):
    """FMUs the demo runs: ``{kind: path}``, the PythonFMU always, the native one when this
    build has it (``--fmu PATH`` adds that file)."""
    from .fmu import build as fmu_module
    from .timedomain.cosim import ensure_fmu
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
        kinds[str(args.fmu)] = ensure_fmu(_params(args), args.fmu, log)
    return kinds


def cmd_demo(args):
    import time as _time
    from pathlib import Path
    from .plots import plot_pad_ratios
    t0 = _time.perf_counter()
    if args.tolerance is not None:
        raise ParameterError(f"--tolerance {args.tolerance:g} changes nothing in demo: it runs "
                             "--step 1e-4 unless --step is given; drop it")
    out = _compare_outputs(args.out, "medium")
    check_file(out / "pad_ratios.png", "--out", is_railtrack_png, "a PNG")
    report = check_file(out / "report.md", "--out", lambda f: f.read_text(
        errors="replace").startswith("# railtrack demo"), "a demo report")
    p = _params(args)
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
    _write_atomic(report, lambda t: t.write_text("\n".join(lines) + "\n"))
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


def cmd_study(args):
    import os
    from pathlib import Path
    from .plots import plot_study
    from .frequency.spectra import QUANTITIES
    from .study import (MAX_SAMPLES, MAX_WORKERS, StudySettings, check_load_range,
                        check_outputs, check_workers, results_digest, run_study, summarise)
    integer("--samples", args.samples, 1, MAX_SAMPLES, "the table is read whole on resume")
    _seed(args)
    if args.workers is not None:
        check_workers(args.workers)
    p = _params(args)
    speed = _speed(args, p)
    workers = args.workers if args.workers is not None else min(os.cpu_count() or 1,
                                                                MAX_WORKERS)
    out = Path(args.out)
    runs = [(args.width, out)]
    if args.tradeoff:
        runs += [(w, out.with_name(f"{out.stem}_w{w:.2f}.csv")) for w in (1.0, 0.75, 0.5, 0.25)
                 if w != args.width]
    from .frequency.roughness import spec_of
    psd, rdoc = _psd(args, p, speed, (10.0, 1000.0))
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
        bar, close = _progress_bar(args, args.samples, f"study width {width:.0%}")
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
    _write_atomic(out.with_suffix(".summary.json"),
                  lambda t: t.write_text(json.dumps(marked("study-summary", doc), indent=1)))
    brief = {k: doc[k] for k in ("samples", "computed", "reused", "rejected", "results_digest",
                                 "out",
                                 "plot", "width", "seed", "damping", "engine", "load_range")}
    brief["roughness"] = rdoc["name"]
    emit(args, {**brief, "summary_file": str(out.with_suffix(".summary.json"))},
         "\n".join(f"{k}: {v}" for k, v in {**brief, "load_range": load_text}.items()))


def cmd_figures(args):
    from .plots import paper_figures
    import dataclasses
    from .frequency.roughness import spec_of
    check_folder(args.out, "--out")
    p = _params(args)
    psd, rdoc = _psd(args, p)
    if args.discrete:  # the README figures of the track models (docs/model.md section 13)
        from .plots_discrete import discrete_figures
        written = discrete_figures(p, args.out, psd=psd, roughness=rdoc["name"],
                                   progress=log, fmt=args.format)
        return emit(args, {"out": str(args.out), "files": [str(w) for w in written]},
                    "\n".join(str(w) for w in written))
    if rdoc["name"] != "parameter-set":  # Figs. 17 and 18 use the parameter set's roughness
        p = dataclasses.replace(p, roughness=spec_of(psd))
    written = paper_figures(p, args.out, progress=log, fmt=args.format)
    emit(args, {"out": str(args.out), "files": [str(w) for w in written]},
         "\n".join(str(w) for w in written))


# --- parser -----------------------------------------------------------------------------

def _coupling_options(c, step_help):
    """``--step --scheme --tolerance --fmu`` of simulate, compare and demo."""
    from .timedomain.stepmap import SCHEMES
    c.add_argument("--step", type=float, help=f"communication step, s ({step_help})")
    c.add_argument("--scheme", choices=SCHEMES, default=SCHEMES[0],
                   help="coupling: hermite (default; implicit, stable up to about 2e-2 s), "
                   "midpoint (explicit, second order), explicit (first order)")
    c.add_argument("--tolerance", type=float, default=None,
                   help="relative force error allowed at the top frequency when --step is "
                   "left out (default 0.01)")
    c.add_argument("--fmu", default=None, help="python (default: fmu_build/RailTrack.fmu, "
                   "built if needed), native (fmu_build/RailTrackNative.fmu) or the path of "
                   "an FMU railtrack built for these parameters (never overwritten)")
def add_load_option(c):
    """``--load N``: the static wheel load the track is linearised at."""
    c.add_argument("--load", type=float, help="static wheel load, N (default: the parameter "
                   "set's; the track is linearised at the equilibrium under it)")


def _roughness_psd_options(c, what=""):
    from .frequency.roughness import NAMED_SPECTRA
    g = c.add_mutually_exclusive_group()
    g.add_argument("--roughness-spectrum", metavar="NAME",
                   choices=("parameter-set", *NAMED_SPECTRA),
                   help=f"roughness PSD{what}: parameter-set (default), iso3095 (ISO 3095:2013 "
                   "limit spectrum of rail roughness, as tabulated by CNOSSOS-EU), "
                   "average-network (CNOSSOS-EU)")
    g.add_argument("--roughness-levels", metavar="FILE.csv",
                   help=f"roughness PSD{what} from 1/3-octave levels as EN 15610 reports them: "
                   "CSV with header wavelength_m,level_db (m; dB re 1 um), contiguous bands")


def build_parser():
    from . import cli_discrete, cli_loads, cli_spectra, cli_wheels
    from .track.damping import LAWS
    parser = _Parser(prog="railtrack", description=__doc__.split("\n")[0],
                     epilog=CONVENTIONS)
    parser.add_argument("--version", action="version", version=f"railtrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def command(name, func, help_, pad=False, damping=False, grid=False, csv=False, needs=()):
        c = sub.add_parser(name, help=help_, description=help_ + " " + CONVENTIONS)
        c.add_argument("--params", help="parameter file (TOML); default: models/uic60_cfr.toml")
        out = c.add_mutually_exclusive_group()
        out.add_argument("--json", action="store_true", help="print one JSON document on stdout")
        if csv:
            out.add_argument("--csv", action="store_true",
                             help="print a CSV table on stdout (header name[unit])")
        c.set_defaults(csv=False, needs=needs)
        if pad:
            c.add_argument("--pad", required=True, choices=("soft", "medium", "stiff"),
                           help="rail-pad characteristic")
        if damping:
            c.add_argument("--damping", choices=LAWS, default="hysteretic",
                           help="damping law of both layers (default hysteretic)")
        if grid:
            c.add_argument("--fmin", type=float, required=True, help="lowest frequency, Hz")
            c.add_argument("--fmax", type=float, required=True, help="highest frequency, Hz")
            c.add_argument("--n", type=int, required=True, help="number of frequencies")
            c.add_argument("--log", action="store_true", help="log spacing (default linear)")
        c.set_defaults(func=func)
        return c

    command("characteristics", cmd_characteristics,
            "Pad and ballast characteristics and their bilinear fits (per support).")
    c = command("equilibrium", cmd_equilibrium,
                "Static equilibrium of the rail on the nonhomogeneous foundation.", pad=True)
    add_load_option(c)
    c.add_argument("--profile", type=int, default=0, help="also print w(x) at this many points")
    c.add_argument("--x-max", type=float, default=5.0, help="profile extent from the load, m")
    cli_discrete.add_discrete_options(c)
    cli_wheels.add_wheel_options(c, cli_wheels.equilibrium)
    c = command("receptance", cmd_receptance, "Rail receptance at the load point (m/N).",
                pad=True, damping=True, grid=True, csv=True)
    c.add_argument("--homogeneous", action="store_true",
                   help="inner zone's stiffnesses everywhere (homogeneous two-layer track)")
    c.add_argument("--undamped", action="store_true", help="no damping in either layer")
    add_load_option(c)
    cli_discrete.add_discrete_options(c)
    cli_wheels.add_wheel_options(c, cli_wheels.receptance)
    c = command("frf", cmd_frf, "Wheel, rail and contact-force FRFs per metre of roughness.",
                pad=True, damping=True, grid=True, csv=True)
    add_load_option(c)
    cli_wheels.add_wheel_options(c, cli_wheels.frf, speed=True)
    cli_spectra.add_track_options(c, cli_spectra.frf)
    c = command("spectrum", cmd_spectrum,
                "1/3-octave bands of wheel and rail vibration velocity and contact force: rms "
                "(m/s, N) and levels (dB re 1e-9 m/s, 1e-6 N) at nominal band labels.",
                pad=True, damping=True, csv=True)
    add_load_option(c)
    cli_wheels.add_wheel_options(c, cli_wheels.spectrum)
    c.add_argument("--speed", type=float, help="running speed, km/h (default: parameter set)")
    _roughness_psd_options(c)
    cli_spectra.add_track_options(c, cli_spectra.spectrum)
    c = command("decay-rate", cli_spectra.cmd_decay_rate,
                "EN 15461 track decay rate (dB/m) per 1/3-octave band 100 Hz-5 kHz, from "
                "transfer receptances to the standard's 29 positions.", damping=True,
                csv=True)
    cli_spectra.add_decay_rate_options(c)
    c = command("calibrate", cmd_calibrate,
                "Show the calibration targets and what the parameter set reaches; "
                "--write recalibrates the reconstructed inputs in place.")
    c.add_argument("--write", action="store_true", help="recalibrate and update the file")
    c = command("calibrate-causal", cmd_calibrate_causal,
                "Fit the causal damping laws of each pad variant to the hysteretic model.")
    c.add_argument("--write", action="store_true", help="write models/causal.json")
    c = command("fit", cmd_fit, "State-space fit of the causal rail receptance (stored in "
                "models/fits; a stale fit is an error).")
    c.add_argument("--pad", choices=("soft", "medium", "stiff"), help="rail-pad characteristic")
    c.add_argument("--all", action="store_true", help="all three pads")
    c.add_argument("--write", action="store_true", help="refit and write models/fits/*.json "
                   "(with --all also the load-grid fits models/load_fits/*.json)")
    c.add_argument("--refit", action="store_true", help="refit now, without writing")
    c.add_argument("--load-grid", action="store_true", help="several wheels: the bogie's "
                   "load-grid MIMO fits models/load_fits/bogie_<layout>.json (any common "
                   "static load in the FMUs; with --write: make them, many minutes)")
    cli_discrete.add_discrete_options(c, law=False)  # discrete: models/bay_fits/
    cli_wheels.add_wheel_options(c, cli_wheels.fit)
    c = command("simulate", cmd_simulate, "Coupled time-domain run: track FMU, rigid wheel, "
                "Hertz contact; writes a CSV and a JSON sidecar.", pad=True, needs=("fmpy",))
    c.add_argument("--roughness", choices=("harmonic", "random", "defect", "profile", "none"),
                   help="roughness kind (required unless --roughness-profile is given); none: "
                   "a smooth rail (--support discrete: the sleeper passing alone)")
    _roughness_psd_options(c, " of --roughness random")
    c.add_argument("--roughness-profile", metavar="FILE.csv",
                   help="measured roughness profile, CSV with header x_m,r_m (m, m; r positive "
                   "where it compresses the contact), x increasing; the wheel runs from the "
                   "first x at --speed")
    c.add_argument("--amplitude", type=float, help="harmonic roughness peak amplitude, m "
                   "(default 1e-6)")
    g = c.add_mutually_exclusive_group()
    g.add_argument("--frequency", type=float, help="harmonic roughness frequency, Hz")
    g.add_argument("--wavelength", type=float, help="harmonic roughness wavelength, m")
    c.add_argument("--speed", type=float, help="running speed, km/h (default parameter set)")
    c.add_argument("--seed", type=int, help="random roughness seed (default 0)")
    c.add_argument("--defect", choices=("flat", "dip"), help="defect kind (default flat)")
    c.add_argument("--depth", type=float, help="defect depth, m (flat: from its length, "
                   "L^2/(16 R), a rounded flat)")
    c.add_argument("--length", type=float, help="defect length, m (default 0.05)")
    c.add_argument("--duration", type=float, required=True, help="simulated time, s")
    _coupling_options(c, "default: the largest step meeting --tolerance at the roughness' "
                      "top frequency")
    c.add_argument("--ramp", type=float, help="fade the roughness in over this time, s "
                   "(default 0.05 for random roughness, else 0)")
    c.add_argument("--output-interval", type=float, help="time between CSV rows, s, a whole "
                   "number of steps (default: every step; the stepping is unchanged)")
    c.add_argument("--out", required=True, help="CSV file (a FILE.json sidecar is written)")
    add_load_option(c)
    cli_loads.add_load_follow_options(c)
    cli_wheels.add_wheel_options(c, cli_wheels.simulate)
    c.add_argument("--in-process", action="store_true",
                   help="step the fitted model in-process instead of through the FMU")
    _bay_options(c, "the wheel rolls over the sleepers at --speed through the bay FMU "
                 "(wheel_position = V t; --fmu python|native|PATH of a discrete build)")
    c = command("compare", cmd_compare, "Random roughness in the time domain against the "
                "frequency domain, per 1/3-octave band; writes plots.", pad=True,
                needs=("fmpy", "matplotlib"))
    c.add_argument("--speed", type=float, help="running speed, km/h (default parameter set)")
    c.add_argument("--window", type=float, default=4.0, help="analysed time, s")
    c.add_argument("--settle", type=float, default=0.5, help="discarded transient, s")
    _coupling_options(c, "default 1e-4; left out with --tolerance given: the largest step "
                      "meeting it at 1000 Hz that divides --window")
    c.add_argument("--seed", type=int, default=0, help="random roughness seed")
    _roughness_psd_options(c)
    c.add_argument("--out", help="folder for plots and the JSON table (default results)")
    add_load_option(c)
    cli_loads.add_filter_option(c)
    cli_wheels.add_wheel_options(c, cli_wheels.compare)
    _bay_options(c, "random roughness and a smooth rail on the rolling bay FMU, bands to "
                 "2.5 kHz, the parametric part apart (compare_discrete_<pad>_<beam>.json)")
    c = command("demo", cmd_demo, "The main job: build the FMU, compare time and frequency "
                "domain for the medium pad at 160 km/h, write plots and a report.",
                needs=("fmpy", "pythonfmu", "matplotlib"))
    c.add_argument("--out", default="results", help="output folder (default results)")
    _coupling_options(c, "default 1e-4")
    c = command("study", cmd_study, "Monte Carlo over the pad tolerance band (frequency "
                "domain) on Dask; results appended to a CSV table, resumable.", damping=True,
                needs=("matplotlib", "distributed"))
    c.add_argument("--samples", type=int, required=True, help="number of pads to draw")
    g = c.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, help="workers of the embedded LocalCluster "
                   "(default: number of cores)")
    g.add_argument("--scheduler", help="address of an existing Dask scheduler")
    g.add_argument("--serial", action="store_true", help="no Dask: compute in this process")
    c.add_argument("--seed", type=int, default=0, help="random seed (sample i depends only "
                   "on the seed and i)")
    c.add_argument("--width", type=float, default=1.0,
                   help="tolerance band as a fraction of its full width, in (0, 1]")
    c.add_argument("--speed", type=float, help="running speed, km/h (default parameter set)")
    c.add_argument("--load-range", type=float, nargs=2, metavar=("LO", "HI"),
                   help="also sample the static wheel load, uniform in [LO, HI] N (0 < LO <= "
                   "HI, HI within every pad's applicability limit); column 'load'")
    _roughness_psd_options(c)
    c.add_argument("--tradeoff", action="store_true",
                   help="also run band widths 100, 75, 50, 25 %% and report the spread")
    c.add_argument("--out", required=True, help="results table (.csv), appended and resumed")
    c = command("figures", cmd_figures, "Plots reproducing the paper's figures 5-18, 85 mm "
                "wide (one journal column), no text below 7 pt.", needs=("matplotlib",))
    c.add_argument("--out", default="results/figures", help="output folder")
    c.add_argument("--format", choices=("png", "pdf", "svg"), default="png",
                   help="file format (default png, 300 dpi)")
    _roughness_psd_options(c, " of Figs. 17 and 18")
    c.add_argument("--discrete", action="store_true", help="instead: the figures and table "
                   "of the track models (discrete supports, Timoshenko rail, decay rates) "
                   "shown in the README")
    c = command("build-fmu", cmd_build_fmu, "Build RailTrack.fmu (PythonFMU), "
                "RailTrackNative.fmu (C, FMI 2.0) and RailTrackNative3.fmu (C, FMI 3.0).",
                needs=("fmpy", "pythonfmu"))
    c.add_argument("--out", help="output folder (default fmu_build/ in a source tree, else "
                   "the user's cache folder; several wheels: its subfolder bogie_<layout>)")
    cli_wheels.add_wheel_options(c, cli_wheels.build_fmu)
    _bay_options(c, "RailTrackBay.fmu, RailTrackBayNative.fmu, RailTrackBayNative3.fmu from "
                 "models/bay_fits (default folder fmu_build/discrete_<beam>)")
    return parser


def _bay_options(c, what):
    """``--support`` and ``--beam`` of the rolling-wheel commands (railtrack.cli_rolling)."""
    c.add_argument("--support", choices=("continuous", "discrete"), default="continuous",
                   help=f"continuous foundation (default) or discrete sleepers: {what}")
    c.add_argument("--beam", choices=("euler-bernoulli", "timoshenko"),
                   help="rail beam of --support discrete (default euler-bernoulli)")


def _check_extras(args):
    """Refuse, before any work, a command whose optional packages are not installed."""
    needs = set(args.needs)
    if getattr(args, "in_process", False):
        needs.discard("fmpy")  # the fitted model stepped in this process
    if getattr(args, "serial", False):
        needs.discard("distributed")
    for module in sorted(needs):
        if importlib.util.find_spec(module) is None:
            need(module, f"'railtrack {args.command}'")  # raises MissingExtraError


def cmd_build_fmu(args):
    from .fmu.build import DEFAULT_OUT, build_fmus
    if getattr(args, "support", "continuous") == "discrete" or getattr(args, "beam", None):
        from .cli_rolling import build_bay
        return build_bay(args, emit)
    check_fmu_outputs(args.out or DEFAULT_OUT)
    built = build_fmus(args.out or DEFAULT_OUT, args.params)
    emit(args, {k: str(v) for k, v in built.items()}, "\n".join(map(str, built.values())))


def main(argv=None):
    try:  # the parser imports the option tables of several layers
        parser = build_parser()
        args = parser.parse_args(argv)
    except KeyboardInterrupt:
        print("railtrack: interrupted", file=sys.stderr)
        return 130
    try:
        _check_extras(args)
        status = args.func(args)
    except RailtrackError as exc:
        print(f"railtrack: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:  # a lazy import of an optional package, found late
        msg = missing_extra_message(exc, f"'railtrack {args.command}'")
        if msg is None:
            raise
        print(f"railtrack: error: {msg}", file=sys.stderr)
        return 2
    except ImportError as exc:  # Ctrl-C inside a C extension's import surfaces as this
        if not isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt):
            raise
        print("railtrack: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a pager or head that closed early
        sys.stderr.close()
        return 0
    except OSError as exc:  # a full disk, a file size limit, a vanished folder, ...
        where = f" {exc.filename}" if exc.filename else ""
        print(f"railtrack: error: cannot write or read{where}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("railtrack: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
