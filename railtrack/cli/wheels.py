"""Command-line options for several wheels on one rail (``--wheels N --spacing S`` or
``--positions X1,X2,...``) and the multi-wheel variants of the commands.

:func:`add_wheel_options` adds the options to a subparser and routes the command to its
multi-wheel variant when they are given; without them the command runs as before.
JSON keys (README, "Several wheels on one rail"): (``wheels``, ``segments``, ``matrix``, per-wheel lists).
"""
import numpy as np

from ..errors import ParameterError, require
from ..frequency.multiwheel import wheel_positions
from ..outputs import MARKER
from .common import (MAX_FREQUENCIES, checked_seed, frequency_grid, params_of, progress_bar,
                     roughness_psd, run_steps, speed_of)
from .discrete import discrete_support
from .output import cplx, emit, log, table
from .runs import emit_run, ramp_of, report_chosen_step, roughness_of, simulate_out
from .timedomain import cmd_compare, cmd_simulate

__all__ = ["add_wheel_options", "positions_of"]


def add_wheel_options(c, multi, speed=False):
    """Add ``--wheels/--spacing/--positions`` (and ``--speed`` if asked) to subparser ``c``.

    ``multi(args, positions)`` runs when wheel options are given; else the subparser's
    command as before.
    """
    g = c.add_argument_group("several wheels on one rail (wheel 1 at x = 0 leads, wheel j "
                             "at x = -(j-1) S; the train runs towards +x)")
    g.add_argument("--wheels", type=int, help="number of wheels N on the rail")
    g.add_argument("--spacing", type=float, help="distance between neighbouring wheels, m")
    g.add_argument("--positions", help="wheel positions X1,X2,... in m (wheel 1 first), "
                   "instead of --wheels/--spacing")
    if speed:
        g.add_argument("--speed", type=float, help="running speed, km/h (default parameter "
                       "set; sets the roughness delay between the wheels)")
    single = c.get_default("func")

    def run(args):
        x = positions_of(args)
        if x is None:
            return single(args)
        require(not getattr(args, "csv", False), "--csv is not available with several wheels "
                "(--wheels/--positions); use --json")
        return multi(args, x)

    c.set_defaults(func=run)
    return c


def positions_of(args):
    """Wheel positions (m) from the options, or ``None`` when none was given."""
    if args.wheels is None and args.spacing is None and args.positions is None:
        return None
    listed = None if args.positions is None else [
        v.strip() for v in args.positions.split(",") if v.strip()]
    return wheel_positions(args.wheels, args.spacing, listed)


def _single_load(args, p):
    """``simulate``/``compare`` with several wheels: the multi-port FMUs serve the parameter
    set's load only."""
    if args.load is not None and args.load != p.load:
        raise ParameterError(f"--load {args.load:.6g} N with several wheels: the multi-port "
                             f"FMU serves the parameter set's load only ({p.load:.6g} N)")


def _grid(args, x):
    """``--fmin --fmax --n`` of a multi-wheel command, bounded by the size of the N x N
    receptance matrices: n N² <= :data:`railtrack.cli.common.MAX_FREQUENCIES` (16 wheels at
    ``--n 5000`` took 84 s, 7.3 GB and 62 MB of JSON: about 6 kB of memory and 50 bytes of
    JSON per frequency and wheel pair)."""
    f = frequency_grid(args)
    cells = f.size * x.size ** 2
    if cells > MAX_FREQUENCIES:
        raise ParameterError(
            f"--n {f.size} with {x.size} wheels asks for {cells:.3g} frequency x wheel-pair "
            f"values (--n x N^2; about {cells * 6e3 / 1e9:.2g} GB of memory and "
            f"{cells * 50 / 1e6:.3g} MB of JSON); at most {MAX_FREQUENCIES}: --n <= "
            f"{MAX_FREQUENCIES // x.size ** 2} with {x.size} wheels, or split the sweep")
    return f


def _served_pad(args, p, x):
    """The multi-port FMUs embed the stored MIMO fit of the layout, made for one pad: any
    other ``--pad`` is refused up front, naming the pad served (it failed later with a bare
    'fmi2ExitInitializationMode failed (fatal)')."""
    from ..statespace.fits import BOGIE_PAD, bogie_fit_path, load_bogie_fit
    committed = bogie_fit_path(p, x).exists()
    served = load_bogie_fit(p, x)["pad"] if committed else BOGIE_PAD  # made for it on demand
    if args.pad != served:
        raise ParameterError(
            f"--pad {args.pad}: the multi-port FMU for wheels at {x.tolist()} m serves pad "
            f"{served} only (its {'stored' if committed else 'on-demand'} fit "
            f"{bogie_fit_path(p, x).name} is of that pad); use --pad {served}")
    if not committed:
        fit_on_demand(args, p, x)


def fit_on_demand(args, p, x):
    """The fit of a layout without a committed one, made (with a progress bar on a
    terminal) and cached when the cache holds no usable one
    (:func:`railtrack.statespace.fitcache.cached_bogie_fit`)."""
    from ..statespace.fitcache import cached_bogie_fit
    from ..statespace.fits import bogie_fit_path
    if bogie_fit_path(p, x).exists():
        return None
    update, close = progress_bar(args, 39, f"fitting {x.size} wheels (once per layout)")
    try:
        return cached_bogie_fit(p, x, None if update is None else lambda k: update(k - 2),
                                log)
    finally:
        close()


def _wheels_doc(args, x):
    return {"pad": args.pad, "positions": x.tolist(), "n_wheels": int(x.size)}


def equilibrium(args, x):
    from ..track.equilibrium import equilibrium_of
    from ..frequency.multiwheel import bogie_equilibrium_of
    if discrete_support(args):
        from .discrete import equilibrium as discrete
        return discrete(args, params_of(args), x, emit)
    p = params_of(args)
    eq = bogie_equilibrium_of(p, args.pad, x, args.load)
    law = eq.law
    k1, k2, k3 = law.slopes
    single = equilibrium_of(p, args.pad, args.load) if x.size == 1 else None
    doc = {**_wheels_doc(args, x), "load": float(eq.loads[0]), "w0": float(eq.w0.max()),
           "l1": single.l1 if single else None, "l2": single.l2 if single else None,
           "w12": law.w12, "w23": law.w23, "k1": k1, "k2": k2, "k3": k3,
           "zones": [{"k_pad": a, "k_ballast": b} for a, b in law.zone_layers()],
           "n_zones": single.n_active if single else len(set(eq.zone_ids)),
           "EI": p.EI, "m": p.m, "ms": p.ms, "d": p.d, "w_limit": p.variant(args.pad).w_limit,
           "iterations": eq.iterations,
           "wheels": [{"x": float(a), "w0": float(w)} for a, w in zip(x, eq.w0)],
           "segments": eq.segments()}
    if args.profile:
        xs = np.linspace(x.min() - args.x_max, x.max() + args.x_max, args.profile)
        doc["x"], doc["w"] = xs.tolist(), eq.displacement(xs).tolist()
    lines = [f"pad {args.pad}, {x.size} wheel(s) of {doc['load']:.6g} N "
             f"(limit {doc['w_limit'] * 1e3:.4f} mm)"]
    lines += [f"wheel {j + 1} at x = {w['x']:8.3f} m: w0 = {w['w0'] * 1e3:.4f} mm"
              for j, w in enumerate(doc["wheels"])]
    lines += ["segments:"] + [
        f"  {_edge(s['start'], '-inf'):>9s} .. {_edge(s['end'], 'inf'):<9s} m  {s['zone']}"
        for s in doc["segments"]]
    if args.profile:
        from .checks import profile_lines
        lines.append(profile_lines(doc))
    emit(args, doc, "\n".join(lines))


def _edge(v, infinite):
    return infinite if v is None else f"{v:.4f}"


def receptance(args, x):
    from ..frequency.multiwheel import bogie_receptance
    if discrete_support(args):
        from .discrete import receptance as discrete
        return discrete(args, params_of(args), frequency_grid(args), x, emit, table, cplx)
    p = params_of(args)
    law = "undamped" if args.undamped else args.damping
    r = bogie_receptance(p, args.pad, _grid(args, x), x, law, args.homogeneous,
                         args.load)
    pd, bd = p.layer_damping(args.pad)
    doc = {**_wheels_doc(args, x), "f": r.f.tolist(), "matrix": cplx(r.alpha), "damping": law,
           "homogeneous": args.homogeneous, "eta_pad": 0.0 if args.undamped else pd.eta,
           "eta_ballast": 0.0 if args.undamped else bd.eta,
           "pad_factor": cplx(r.pad_factor), "ballast_factor": cplx(r.ballast_factor)}
    if x.size == 1:
        doc["real"], doc["imag"] = r.alpha[:, 0, 0].real.tolist(), r.alpha[:, 0, 0].imag.tolist()
    from .checks import add_missing, provenance
    doc = add_missing(doc, provenance(args, p, args.load))
    N = x.size
    head = "f Hz     " + "".join(f"  |a{j + 1}{k + 1}| m/N    " for j in range(N)
                                 for k in range(j, N))
    rows = [f"{f:9.3f}" + "".join(f"  {abs(a[j, k]):13.6e}" for j in range(N)
                                   for k in range(j, N)) for f, a in zip(r.f, r.alpha)]
    emit(args, doc, "\n".join([head] + rows))


def frf(args, x):
    from ..frequency.bogie import bogie_frfs
    p = params_of(args)
    speed = speed_of(args, p)
    h = bogie_frfs(p, args.pad, _grid(args, x), x, args.damping, args.load, speed_ms=speed)
    doc = {**_wheels_doc(args, x), "f": h.f.tolist(),
           **{k: [cplx(col) for col in getattr(h, k).T]
              for k in ("contact_force", "wheel_displacement", "rail_displacement")},
           "speed": speed, "wheel_mass": h.wheel_mass,
           "contact_stiffness": float(h.contact_stiffness[0]), "eta_contact": h.eta_contact,
           "damping": args.damping}
    from .checks import add_missing, provenance
    doc = add_missing(doc, provenance(args, p, args.load))
    N = x.size
    head = "f Hz     " + "".join(f"  |H_Q{j + 1}| N/m    |H_u{j + 1}|    |H_w{j + 1}|"
                                 for j in range(N))
    rows = [f"{h.f[i]:9.3f}" + "".join(
        f"  {abs(h.contact_force[i, j]):12.5e}  {abs(h.wheel_displacement[i, j]):8.5f}  "
        f"{abs(h.rail_displacement[i, j]):8.5f}" for j in range(N)) for i in range(h.f.size)]
    emit(args, doc, "\n".join([head] + rows))


def spectrum(args, x):
    from ..frequency.bogie import bogie_band_spectra
    from ..frequency.spectra import QUANTITIES, level_db, nominal_band
    p = params_of(args)
    speed = speed_of(args, p)
    psd, rdoc = roughness_psd(args, p, speed, (10.0, 1000.0))
    s = bogie_band_spectra(p, args.pad, x, args.damping, load=args.load, psd=psd,
                           speed_ms=speed)
    from .checks import check_dynamic_force
    check_dynamic_force(args, s.contact_force_rms, p.load if args.load is None else args.load)
    doc = {**_wheels_doc(args, x), "band_centre": s.band_centre.tolist(),
           "band_nominal": nominal_band(s.band_centre).tolist(),
           "roughness_rms": s.roughness_rms.tolist(), "speed": speed, "speed_kmh": speed * 3.6,
           "damping": args.damping, "roughness_source": rdoc}
    for q in QUANTITIES:
        doc[q] = getattr(s, q).tolist()
        doc[q.replace("_rms", "_level")] = level_db(getattr(s, q), q).tolist()
    from .checks import add_missing, provenance
    doc = add_missing(doc, provenance(args, p, args.load))
    N = x.size
    head = "band Hz " + "".join(f"  wheel{j + 1} m/s   rail{j + 1} m/s    force{j + 1} N "
                                for j in range(N))
    rows = [f"{c:7.1f}" + "".join(
        f"  {s.wheel_velocity_rms[j, i]:11.4e}  {s.rail_velocity_rms[j, i]:11.4e}  "
        f"{s.contact_force_rms[j, i]:11.4e}" for j in range(N))
        for i, c in enumerate(s.band_centre)]
    emit(args, doc, "\n".join([head] + rows))


def fit(args, x):
    """``fit --wheels N --spacing S``: the MIMO fit of the causal receptance matrix
    (``--write``: refit and store ``models/fits/bogie_<layout>.json``; ``--refit``: refit
    without writing; else the stored fit, checked for staleness)."""
    from ..statespace.fits import (BOGIE_PAD, bogie_fit_document, bogie_fit_path, load_bogie_fit,
                       make_bogie_fit, write_bogie_fit)
    from ..outputs import check_file
    from ..statespace.fits import is_fit_file
    p = params_of(args)
    require(getattr(args, "support", "continuous") == "continuous",
            "fit --support discrete: one wheel only (leave out --wheels/--positions)")
    require(args.pad in (None, BOGIE_PAD) and not args.all,
            f"fit with several wheels: the fit is made for pad {BOGIE_PAD} only (--pad "
            f"{BOGIE_PAD} or leave it out; no --all)")
    if getattr(args, "load_grid", False):
        return _fit_load_grid(args, p, x)
    if args.write:
        check_file(bogie_fit_path(p, x), "fit --write", is_fit_file, "a state-space fit")
    if args.write or args.refit:
        mfit, eq = make_bogie_fit(p, x)
        doc = bogie_fit_document(p, BOGIE_PAD, mfit, eq)
        if args.write:
            log(f"wrote {write_bogie_fit(p, doc)}")
    else:
        doc = load_bogie_fit(p, x)
    keys = ("A", "B", "C", "D", "order", "band", "positions", "n_wheels", "max_rel_error_6_700",
            "max_rel_error_band", "passive", "poles", "passivity_margin", "static_rel_error",
            "static_deflection", "static_load", "parameter_digest")
    out = {k: doc[k] for k in keys}
    emit(args, out, f"{x.size} wheels at {x.tolist()} m: order {doc['order']}, max rel error "
         f"{doc['max_rel_error_6_700'] * 100:.3f} % (6-700 Hz, of the largest entry), passive "
         f"{doc['passive']}")


def _fit_load_grid(args, p, x):
    """``fit --load-grid --positions ...``: the bogie's load-grid fits (``--write``: make and
    store them; else the stored ones, checked for staleness): their summary."""
    from ..outputs import check_file
    from ..statespace.bogieloadfits import (bogie_load_fits_path, make_bogie_load_fits,
                                            read_bogie_load_fits, write_bogie_load_fits)
    from ..statespace.loadfits import is_load_fits_file, load_fit_document
    if args.write:
        check_file(bogie_load_fits_path(p, x), "fit --write", is_load_fits_file, "load fits")
        doc = make_bogie_load_fits(p, x, progress=log)
        log(f"wrote {write_bogie_load_fits(p, doc)}")
    else:
        doc = read_bogie_load_fits(p, x)
    out = {"positions": doc["positions"], "pad": doc["pad"], "load_fits": load_fit_document(doc),
           "unrefined_intervals": doc.get("unrefined_intervals", [])}
    s = out["load_fits"]
    emit(args, out, f"{x.size} wheels at {x.tolist()} m: {s['grid_loads']} grid loads "
         f"{s['load_min']:g}-{s['load_max']:g} N, dense check at {s['dense_loads']} loads: max "
         f"error {s['dense_max_rel_error_6_700'] * 100:.3f} % (6-700 Hz), all passive "
         f"{s['dense_all_passive']}")


def build_fmu(args, x):
    """``build-fmu --wheels N --spacing S``: the multi-port FMUs of that layout."""
    from .checks import check_fmu_outputs
    from ..fmu.build import build_fmus, default_out
    positions = x if x.size > 1 else None
    if positions is not None and getattr(args, "model_exchange_load_filter", False):
        raise ParameterError("--model-exchange-load-filter is for one wheel (the multi-port "
                             "FMUs have no load-following model yet)")
    check_fmu_outputs(args.out if args.out is not None else default_out(positions))
    if positions is not None:
        fit_on_demand(args, params_of(args), x)
    built = build_fmus(args.out, args.params, positions=positions,
                       me_load_filter=getattr(args, "model_exchange_load_filter", False))
    emit(args, {k: str(v) for k, v in built.items()}, "\n".join(map(str, built.values())))


def simulate(args, x):
    """``simulate --wheels N --spacing S``: N wheels on the multi-port track FMU; CSV
    columns per wheel (``contact_force_J``, ...; one wheel: ``simulate`` as before)."""
    from .checks import Deferred, checked_duration, refuse_unused
    from ..timedomain.cosim_wheels import check_step_wheels, resolve_bogie_fmu, simulate_wheels
    if x.size == 1:
        return cmd_simulate(args)
    from .loads import open_wheels_track, wheels_load_follow
    p = params_of(args)
    profile, f_c = wheels_load_follow(args, x.size)  # --load-profile, --load-filter-frequency
    _single_load(args, p)
    speed = speed_of(args, p)
    require(not args.in_process, "--in-process is not available with several wheels; the "
            "multi-port FMU is used")
    require(args.scheme in (None, "hermite"), f"--scheme {args.scheme}: several wheels are "
            "coupled with --scheme hermite only")
    args.scheme = "hermite"
    out = simulate_out(args)
    refuse_unused(args)
    _served_pad(args, p, x)
    rough, rmeta, rdoc = roughness_of(args, p, speed, args.step)
    args.tolerance = 0.01 if args.tolerance is None else args.tolerance
    args.step, info = check_step_wheels(p, x, rough, args.step, speed, args.tolerance)
    report_chosen_step(args, info)
    n = run_steps(args.duration, args.step)
    if args.roughness == "random" and info["step_chosen"]:
        rough, rmeta, rdoc = roughness_of(args, p, speed, args.step)
    ramp = ramp_of(args)
    checked_duration(args, n, ramp)
    update, close = progress_bar(args, n, "simulate")
    with Deferred(update) as interrupt:  # Ctrl-C between steps, never inside the FMU
        track = open_wheels_track(p, lambda: resolve_bogie_fmu(p, x, args.fmu, log),
                                  args.pad, profile, f_c)
        try:
            if profile is None:
                run = simulate_wheels(track, p, rough, args.duration, args.step, speed,
                                      interrupt.progress, ramp, args.output_interval,
                                      args.tolerance)
            else:
                from ..timedomain.loadprofile import simulate_wheels_with_profile
                run = simulate_wheels_with_profile(
                    track, p, rough, profile, args.duration, args.step, speed, ramp,
                    progress=interrupt.progress, output_interval=args.output_interval,
                    tolerance=args.tolerance)
        finally:
            close()
            track.close()
    from .checks import check_rail_deflection, warnings_of
    check_rail_deflection(args, p, args.pad, run)
    cols = run.columns()
    units = {"contact_force": "N, at t", "wheel_displacement": "m, total, downward",
             "rail_displacement": "m, total, downward", "roughness": "m (met by wheel J)",
             "contact_lost": "0/1 (open since the previous row)", "wheel_velocity": "m/s",
             "rail_velocity": "m/s", "wheel_load": "N, the profile's static load of wheel J"}
    meta = {MARKER: "simulate", "command": "simulate", "pad": args.pad,
            "roughness": args.roughness, "speed": speed, "duration": run.meta["duration"],
            "step": args.step, "scheme": "hermite", "track": "FMU",
            "fmu": str(track.path), "fmu_parameter_digest": track.parameter_digest,
            "parameter_set": p.source, "parameter_digest": p.digest,
            "columns": {"time": "s", **{k: units[k.rsplit("_", 1)[0]] for k in cols
                                        if k != "time"}},
            "roughness_source": rdoc, **rmeta, **run.meta, "warnings": warnings_of(args)}
    if f_c or profile is not None:  # the options' keys (absent: today's sidecar)
        meta["load_filter_frequency"] = f_c
    emit_run(args, out, cols, meta, run, info, n_wheels=int(x.size), positions=x.tolist(),
             warnings=warnings_of(args))


def compare(args, x):
    """``compare --wheels N --spacing S``: per-wheel band rms, time domain (multi-port FMU)
    against the coupled frequency domain; JSON/text table per wheel (no plots)."""
    from .checks import Deferred
    from ..timedomain.compare import compare_random_wheels
    from ..frequency.spectra import QUANTITIES, band_ratio_db, nominal_band
    if x.size == 1:
        return cmd_compare(args)
    require(args.scheme in (None, "hermite"), f"--scheme {args.scheme}: several wheels are "
            "coupled with --scheme hermite only")
    from .checks import refuse_unused, warn, warnings_of
    from .loads import open_wheels_track, wheels_load_follow
    from ..timedomain.cosim_wheels import resolve_bogie_fmu
    refuse_unused(args)
    p = params_of(args)
    profile, f_c = wheels_load_follow(args, x.size)  # --load-profile, --load-filter-frequency
    _single_load(args, p)
    _served_pad(args, p, x)
    speed = speed_of(args, p)
    psd, rdoc = roughness_psd(args, p, speed, (20.0, 1000.0))
    step = 1e-4 if args.step is None and args.tolerance is None else args.step
    with Deferred() as interrupt:  # Ctrl-C between steps, never inside the FMU
        centre, res, run, meta = compare_random_wheels(
            p, x, args.pad, args.window, args.settle, step, checked_seed(args), args.fmu,
            progress=interrupt.progress, tolerance=args.tolerance or 0.01, log=log,
            speed_ms=speed, psd=psd, profile=profile, load_filter_frequency=f_c,
            open_track=lambda: open_wheels_track(
                p, lambda: resolve_bogie_fmu(p, x, args.fmu, log), args.pad, profile, f_c))
    if meta.get("contact_lost"):
        warn(args, "the contact was lost during the run: the linear frequency domain assumes "
                   "a closed contact, so the band differences compare different models")
    curve = meta.get("static_curve")
    if curve is not None and curve["max_relative_deviation"] is None:
        warn(args, f"rail level along the load profile {curve['note']}")
    diff = {q: band_ratio_db(res["time_domain"][q], res["causal"][q]) for q in QUANTITIES}
    sel = (centre > 31.5 * 0.95) & (centre < 630 * 1.05)
    worst = float(max(np.abs(d[:, sel]).max() for d in diff.values()))
    doc = {"band_centre": centre.tolist(), "band_nominal": nominal_band(centre).tolist(),
           **{k: {q: v.tolist() for q, v in d.items()} for k, d in (
               ("time_domain", res["time_domain"]), ("frequency_domain_causal", res["causal"]),
               ("frequency_domain_hysteretic", res["hysteretic"]))},
           "difference_db": {q: v.tolist() for q, v in diff.items()},
           "max_abs_difference_db_31_5_630": worst, "roughness_source": rdoc, **meta}
    if profile is not None:
        doc["warnings"] = warnings_of(args)
    rows = [f"wheel {j + 1} at {xj:g} m: band Hz, time - causal frequency domain dB "
            "(contact force, wheel velocity, rail velocity)" + "".join(
                f"\n{nominal_band(c):8g} " + " ".join(f"{diff[q][j, i]:7.3f}" for q in QUANTITIES)
                for i, c in enumerate(centre)) for j, xj in enumerate(x)]
    emit(args, doc, "\n".join(rows) + f"\nmax |time - frequency domain| (31.5-630 Hz, all "
         f"wheels): {worst:.3f} dB" + _profile_lines(doc))


def _profile_lines(doc):
    """``compare --wheels N --load-profile``: the common load of the frequency domain and
    the rail level against the equilibrium along the profile, per wheel (text output)."""
    if "load_profile" not in doc:
        return ""
    lp = doc["load_profile"]
    means = ", ".join(f"{F:.6g}" for F in lp["mean_load"])
    lines = [f" (frequency domain at one common load {doc['load']:.6g} N, the mean of the "
             f"wheels' window means {means} N; per-wheel load differences are not in it)"]
    curve = doc["static_curve"]
    if curve.get("wheels"):
        lines.append(f"rail level against the equilibrium under the wheels' quasi-static "
                     f"loads (t = {curve['from_time']:.3g} to {curve['to_time']:.3g} s):")
        lines += [f"wheel {w['wheel']}: largest {w['max_relative_deviation']:.3%} at t = "
                  f"{w['at_time']:.3g} s ({w['load_at_it']:.6g} N)" for w in curve["wheels"]]
    return "\n".join(lines)
