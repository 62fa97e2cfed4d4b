"""Command line ``railtrack``: a thin layer over the library.

Units are SI (N, m, s, kg); frequencies given to and printed for users are in Hz.
Displacements and forces are positive downward (along the wheel load); harmonic time
dependence is ``exp(+i ω t)``, so a damped passive receptance has ``Im α <= 0``.
With ``--json`` exactly one JSON document goes to stdout; progress and logs go to stderr.
Errors: one line on stderr, exit status 2.
"""
import argparse
import json
import sys

import numpy as np

from .errors import ParameterError, RailtrackError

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


def frequency_grid(args):
    """``--fmin --fmax --n [--log]``: linear (or log) grid, endpoints included, Hz."""
    if not (np.isfinite(args.fmin) and args.fmin > 0):
        raise ParameterError(f"--fmin must be a finite frequency > 0 Hz, got {args.fmin}")
    if not (np.isfinite(args.fmax) and args.fmax >= args.fmin):
        raise ParameterError(f"--fmax must be finite and >= --fmin ({args.fmin} Hz), "
                             f"got {args.fmax}")
    if args.n < 1:
        raise ParameterError(f"--n must be an integer >= 1, got {args.n}")
    if args.n == 1 and args.fmax != args.fmin:
        raise ParameterError("--n 1 needs --fmin equal to --fmax (one frequency)")
    space = np.geomspace if args.log else np.linspace
    return space(args.fmin, args.fmax, args.n)


def _params(args):
    from .track import load_parameters
    return load_parameters(args.params)


# --- commands ---------------------------------------------------------------------------

def cmd_characteristics(args):
    p = _params(args)
    v = {name: p.variant(name) for name in ("soft", "medium", "stiff")}
    fits = [v[n].pad_fit for n in v] + [v["medium"].ballast_fit]
    doc = [{"name": f.name, "u": f.u.tolist(), "Q": f.Q.tolist(),
            "k_elastic": f.law.k_elastic, "k_rigid": f.law.k_rigid,
            "u_transition": f.law.u_transition, "rms_error": f.rms_error,
            "q_max": f.q_max} for f in fits]
    lines = [f"{'name':8s} {'k_elastic N/m':>14s} {'k_rigid N/m':>14s} {'u_0 mm':>8s} "
             f"{'rms %':>6s}"]
    lines += [f"{d['name']:8s} {d['k_elastic']:14.6e} {d['k_rigid']:14.6e} "
              f"{d['u_transition'] * 1e3:8.4f} {d['rms_error'] * 100:6.3f}" for d in doc]
    emit(args, doc, "\n".join(lines))


def cmd_equilibrium(args):
    from .equilibrium import equilibrium_of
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
    emit(args, doc, text)


def cmd_receptance(args):
    from .receptance import rail_receptance
    p = _params(args)
    law = "undamped" if args.undamped else args.damping
    r = rail_receptance(p, args.pad, frequency_grid(args), law, homogeneous=args.homogeneous)
    pd, bd = p.layer_damping(args.pad)
    doc = {"f": r.f.tolist(), "real": r.alpha.real.tolist(), "imag": r.alpha.imag.tolist(),
           "damping": law, "homogeneous": args.homogeneous, "pad": args.pad,
           "eta_pad": 0.0 if args.undamped else pd.eta,
           "eta_ballast": 0.0 if args.undamped else bd.eta,
           "pad_factor": cplx(r.pad_factor), "ballast_factor": cplx(r.ballast_factor)}
    text = "\n".join(["f Hz        |alpha| m/N    phase deg"] + [
        f"{f:9.3f}  {abs(a):13.6e}  {np.degrees(np.angle(a)):9.3f}" for f, a in zip(r.f, r.alpha)])
    emit(args, doc, text)


def cmd_frf(args):
    from .interaction import track_frfs
    p = _params(args)
    h = track_frfs(p, args.pad, frequency_grid(args), args.damping)
    doc = {"f": h.f.tolist(), "contact_force": cplx(h.contact_force),
           "wheel_displacement": cplx(h.wheel_displacement),
           "rail_displacement": cplx(h.rail_displacement), "wheel_mass": h.wheel_mass,
           "contact_stiffness": h.contact_stiffness, "eta_contact": h.eta_contact,
           "damping": args.damping, "pad": args.pad}
    text = "\n".join(["f Hz        |H_Q| N/m      |H_u|      |H_w|"] + [
        f"{f:9.3f}  {abs(q):13.6e}  {abs(u):9.5f}  {abs(w):9.5f}" for f, q, u, w in
        zip(h.f, h.contact_force, h.wheel_displacement, h.rail_displacement)])
    emit(args, doc, text)


def _speed(args, p):
    if args.speed is None:
        return p.speed
    if not (np.isfinite(args.speed) and args.speed > 0):
        raise ParameterError(f"--speed must be a finite speed > 0 km/h, got {args.speed}")
    return args.speed / 3.6


def cmd_spectrum(args):
    from .spectra import band_spectra
    p = _params(args)
    speed = _speed(args, p)
    s = band_spectra(p, args.pad, args.damping, speed)
    doc = {"band_centre": s.band_centre.tolist(),
           "wheel_velocity_rms": s.wheel_velocity_rms.tolist(),
           "rail_velocity_rms": s.rail_velocity_rms.tolist(),
           "contact_force_rms": s.contact_force_rms.tolist(),
           "roughness_rms": s.roughness_rms.tolist(), "speed": speed,
           "damping": args.damping, "pad": args.pad}
    text = "\n".join(["band Hz   wheel m/s     rail m/s      force N"] + [
        f"{c:8.1f}  {a:12.4e}  {b:12.4e}  {q:12.4e}" for c, a, b, q in
        zip(s.band_centre, s.wheel_velocity_rms, s.rail_velocity_rms, s.contact_force_rms)])
    emit(args, doc, text)


def cmd_calibrate(args):
    from .calibration import calibrate, targets, write_calibration
    from .track import DEFAULT_PARAMS
    p = _params(args)
    if args.write:
        values = calibrate(p, progress=log)
        write_calibration(args.params or DEFAULT_PARAMS, values)
        p = _params(args)
    rows = targets(p)
    doc = {"targets": [{"name": t.name, "target": t.target, "reached": t.reached, "ok": t.ok}
                       for t in rows], "all_ok": all(t.ok for t in rows)}
    text = "\n".join(f"{'ok ' if t.ok else 'MISS'} {t.name:40s} target {t.target:24s} "
                     f"reached {t.reached:.6g}" for t in rows)
    emit(args, doc, text)
    return 0 if doc["all_ok"] else 1


def cmd_calibrate_causal(args):
    from .causal import calibrate_all, write_causal
    from .track import load_parameters
    # the causal file being replaced may be stale: read the set without it
    p = load_parameters(args.params, causal=False)
    doc = calibrate_all(p, progress=log)
    if args.write:
        write_causal(p.causal_path, doc)
    emit(args, doc, "\n".join(f"{k}: max {v['record']['max_abs_db_25_630']:.2f} dB, rms "
                              f"{v['record']['rms_db_25_630']:.2f} dB (bands 25-630 Hz)"
                              for k, v in doc["variants"].items()))


def cmd_fit(args):
    from .fits import fit_document, load_fit, make_fit, write_fit
    from .track import PAD_NAMES
    p = _params(args)
    if not args.all and not args.pad:
        raise ParameterError("fit: give --pad soft|medium|stiff or --all")
    pads = PAD_NAMES if args.all else (args.pad,)
    docs = {}
    for pad in pads:
        if args.write or args.refit:
            fit, eq = make_fit(p, pad)
            docs[pad] = fit_document(p, pad, fit, eq)
            if args.write:
                log(f"wrote {write_fit(p, pad, docs[pad])}")
        else:
            docs[pad] = load_fit(p, pad)
    keys = ("A", "B", "C", "D", "order", "band", "max_rel_error_6_700", "max_rel_error_band",
            "passive", "poles", "passivity_margin", "static_rel_error", "static_deflection",
            "static_load", "parameter_digest")
    out = {k: {key: d[key] for key in keys} for k, d in docs.items()}
    text = "\n".join(f"{k}: order {d['order']}, max rel error {d['max_rel_error_6_700'] * 100:.3f} % "
                     f"(6-700 Hz), {d['max_rel_error_band'] * 100:.3f} % (band {d['band']} Hz), "
                     f"passive {d['passive']} (margin {d['passivity_margin']:.3g})"
                     for k, d in out.items())
    emit(args, out[pads[0]] if len(pads) == 1 else out, text)


def cmd_figures(args):
    from .plots import paper_figures
    p = _params(args)
    written = paper_figures(p, args.out, progress=log)
    emit(args, {"out": str(args.out), "files": [str(w) for w in written]},
         "\n".join(str(w) for w in written))


# --- parser -----------------------------------------------------------------------------

def build_parser():
    from .damping import LAWS
    parser = _Parser(prog="railtrack", description=__doc__.split("\n")[0],
                     epilog=CONVENTIONS)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def command(name, func, help_, pad=False, damping=False, grid=False):
        c = sub.add_parser(name, help=help_, description=help_ + " " + CONVENTIONS)
        c.add_argument("--params", help="parameter file (TOML); default: models/uic60_cfr.toml")
        c.add_argument("--json", action="store_true", help="print one JSON document on stdout")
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
    c.add_argument("--load", type=float, help="wheel load, N (default: the parameter set's)")
    c.add_argument("--profile", type=int, default=0, help="also print w(x) at this many points")
    c.add_argument("--x-max", type=float, default=5.0, help="profile extent from the load, m")
    c = command("receptance", cmd_receptance, "Rail receptance at the load point (m/N).",
                pad=True, damping=True, grid=True)
    c.add_argument("--homogeneous", action="store_true",
                   help="inner zone's stiffnesses everywhere (homogeneous two-layer track)")
    c.add_argument("--undamped", action="store_true", help="no damping in either layer")
    command("frf", cmd_frf, "Wheel, rail and contact-force FRFs per metre of roughness.",
            pad=True, damping=True, grid=True)
    c = command("spectrum", cmd_spectrum,
                "1/3-octave band rms of wheel speed, rail speed and contact force.",
                pad=True, damping=True)
    c.add_argument("--speed", type=float, help="running speed, km/h (default: parameter set)")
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
    c.add_argument("--write", action="store_true", help="refit and write models/fits/*.json")
    c.add_argument("--refit", action="store_true", help="refit now, without writing")
    c = command("figures", cmd_figures, "PNG plots reproducing the paper's figures 5-18.")
    c.add_argument("--out", default="results/figures", help="output folder")
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except RailtrackError as exc:
        print(f"railtrack: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into a pager or head that closed early
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("railtrack: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
