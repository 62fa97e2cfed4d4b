"""The physics commands: ``characteristics``, ``equilibrium``, ``receptance``, ``frf``,
``spectrum``, ``decay-rate``, ``calibrate``, ``calibrate-causal`` and ``figures``
(frequency domain; the discrete-support and several-wheels variants are routed to
:mod:`railtrack.cli.discrete`, :mod:`railtrack.cli.spectra` and :mod:`railtrack.cli.wheels`
by the parser)."""
import numpy as np

from ..errors import integer, positive, require
from ..extras import need
from ..outputs import check_file, check_folder
from .checks import add_missing, check_dynamic_force, profile_lines, provenance, provenance_line
from .common import MAX_PROFILE, frequency_grid, params_of, roughness_psd, speed_of
from .discrete import discrete_support
from .output import cplx, emit, log, table
from .spectra import frf_columns, say_warnings, track_model

__all__ = ["cmd_characteristics", "cmd_equilibrium", "cmd_receptance", "cmd_frf",
           "cmd_spectrum", "cmd_calibrate", "cmd_calibrate_causal", "cmd_figures",
           "add_decay_rate_options", "cmd_decay_rate"]


def cmd_characteristics(args):
    p = params_of(args)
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
    from ..track.equilibrium import equilibrium_of
    integer("--profile", args.profile, 0, MAX_PROFILE, "points of the printed w(x)")
    if args.profile:
        positive("--x-max", args.x_max, "m")
    if discrete_support(args):
        from .discrete import equilibrium
        return equilibrium(args, params_of(args), None, emit)
    p = params_of(args)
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
    from ..frequency.receptance import rail_receptance
    if discrete_support(args):
        from .discrete import receptance
        return receptance(args, params_of(args), frequency_grid(args), None, emit, table, cplx)
    p = params_of(args)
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
    from ..frequency.interaction import track_frfs
    p = params_of(args)
    h = track_frfs(p, args.pad, frequency_grid(args), args.damping, load=args.load)
    doc = {"f": h.f.tolist(), "contact_force": cplx(h.contact_force),
           "wheel_displacement": cplx(h.wheel_displacement),
           "rail_displacement": cplx(h.rail_displacement), "wheel_mass": h.wheel_mass,
           "contact_stiffness": h.contact_stiffness, "eta_contact": h.eta_contact,
           "damping": args.damping, "pad": args.pad}
    doc = add_missing(doc, provenance(args, p, args.load))
    csv, text = frf_columns(h)
    table(args, doc, csv, text, comment=provenance_line(doc))


def cmd_spectrum(args):
    from ..frequency.spectra import LEVEL_UNITS, UNITS, band_spectra
    p = params_of(args)
    speed = speed_of(args, p)
    psd, rdoc = roughness_psd(args, p, speed, (10.0, 1000.0))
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
    from ..frequency.calibration import calibrate, targets, write_calibration
    from ..resources import check_writable
    from ..track.parameters import DEFAULT_PARAMS, load_parameters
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
    from ..frequency.causal import calibrate_all, check_causal_output, write_causal
    from ..resources import check_writable
    from ..track.parameters import load_parameters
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


def cmd_figures(args):
    from ..plots import paper_figures
    import dataclasses
    from ..frequency.roughness import spec_of
    check_folder(args.out, "--out")
    p = params_of(args)
    psd, rdoc = roughness_psd(args, p)
    if args.rolling:  # the README figure of the rolling wheel (docs/rolling.md)
        require(not args.discrete, "--rolling and --discrete are separate runs; give one")
        need("fmpy", "figures --rolling")
        from ..plots_rolling import rolling_figures
        written = rolling_figures(p, args.out, progress=log, fmt=args.format)
        return emit(args, {"out": str(args.out), "files": [str(w) for w in written]},
                    "\n".join(str(w) for w in written))
    if args.discrete:  # the README figures of the track models (docs/model.md section 13)
        from ..plots_discrete import discrete_figures
        written = discrete_figures(p, args.out, psd=psd, roughness=rdoc["name"],
                                   progress=log, fmt=args.format)
        return emit(args, {"out": str(args.out), "files": [str(w) for w in written]},
                    "\n".join(str(w) for w in written))
    if rdoc["name"] != "parameter-set":  # Figs. 17 and 18 use the parameter set's roughness
        p = dataclasses.replace(p, roughness=spec_of(psd))
    written = paper_figures(p, args.out, progress=log, fmt=args.format)
    emit(args, {"out": str(args.out), "files": [str(w) for w in written]},
         "\n".join(str(w) for w in written))


def add_decay_rate_options(c):
    """Options of ``decay-rate`` (besides ``--damping --json --csv``)."""
    from .discrete import add_discrete_options
    c.add_argument("--pad", choices=("soft", "medium", "stiff"), default="medium",
                   help="rail-pad characteristic (default medium)")
    add_discrete_options(c)
    # the accelerometer (and the loaded wheel) at mid-span unless told: EN 15461 6.7
    c.set_defaults(bay_position=None)
    g = c.add_mutually_exclusive_group()
    g.add_argument("--load", type=float, help="static wheel load at the accelerometer, N "
                   "(default: the parameter set's): the supports near it are preloaded")
    g.add_argument("--unloaded", action="store_true",
                   help="the unloaded track: every support on its elastic branch")
    c.add_argument("--plot", metavar="FILE.png", help="also write a figure of the decay rate "
                   "(png, pdf or svg)")


def cmd_decay_rate(args):
    from ..frequency.decay import EN15461_POSITIONS_BAYS, track_decay_rate
    from ..outputs import check_file, is_railtrack_figure
    if args.plot:  # checked before the work
        check_file(args.plot, "--plot", is_railtrack_figure, "a figure")
    p = params_of(args)
    if args.support == "continuous":
        require(args.bay_position is None, "--bay-position needs --support discrete (a "
                "continuous foundation has no bays)")
        require(args.law is None, "--law needs --support discrete")
    model = track_model(args, 0.5)
    r = track_decay_rate(p, args.pad, model, args.damping, args.load, args.unloaded)
    doc = {"band_nominal": r.band_nominal.tolist(), "band_centre": r.band_centre.tolist(),
           "decay_rate": r.decay_rate.tolist(),
           "units": {"decay_rate": "dB/m", "band_nominal": "Hz", "band_centre": "Hz",
                     "positions": "m", "excitation_x": "m"},
           "pad": args.pad, "damping": args.damping, **model.describe(),
           "load": r.load, "unloaded": bool(args.unloaded),
           "excitation_x": r.excitation_x,
           "positions": r.positions.tolist(), "positions_bays": list(EN15461_POSITIONS_BAYS),
           "floor": r.floor, "suitable": r.suitable.tolist(),
           "far_field_drop_db": r.far_field_drop_db.tolist(),
           "method": "EN 15461:2008+A1:2010 Formula 1: DR = 4.343 / sum(|A(x_n)|^2/|A(x_0)|^2 "
                     "dx_n); A the band mean square of the transfer receptance from the force "
                     "point x_0 (accelerometer; the loaded wheel) to x_0 + x_n; 29 positions, "
                     "0 to 66 bays; dx_n per Annex A.2",
           "warnings": list(r.warnings)}
    if args.plot:
        from ..plots_discrete import plot_decay_rate
        doc["plot"] = str(plot_decay_rate([r], args.plot, p, [_label(r)]))
    say_warnings(args, r.warnings)
    table(args, doc, [("band_nominal", "Hz", r.band_nominal),
                      ("band_centre", "Hz", r.band_centre),
                      ("decay_rate", "dB/m", r.decay_rate),
                      ("suitable", "1", r.suitable.astype(float))],
          comment=_decay_summary(r))


def _label(r):
    load = "unloaded" if r.load is None else f"{r.load / 1e3:.0f} kN"
    return f"{r.model.support}, {r.model.beam}, {load}"


def _decay_summary(r):
    return (f"EN 15461 decay rate; {_label(r)}; accelerometer at {r.excitation_x:.4g} m "
            f"(bay position {r.model.bay_position:g})")
