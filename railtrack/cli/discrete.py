"""Command-line options of the discrete-support / Timoshenko track (docs/model.md section 11).

``--support continuous|discrete``, ``--beam euler-bernoulli|timoshenko``,
``--bay-position XI`` and ``--law bilinear|curve`` on ``equilibrium`` and ``receptance``.
This module imports nothing of the command line: the caller passes its output helpers
(``emit``, ``table``, ``cplx``), so there is no import circle.
"""
import sys

import numpy as np

from ..errors import ParameterError, require

__all__ = ["add_discrete_options", "is_discrete", "check_bay_position_option",
           "check_discrete_options", "discrete_support", "equilibrium",
           "receptance", "fit"]

PROFILE_POINTS = 401
"""Points of the discrete ``profile`` when ``--profile`` is not given."""


def add_discrete_options(c, law=True):
    """Add ``--support --beam --bay-position [--law]`` to subparser ``c``."""
    g = c.add_argument_group("track model (docs/model.md section 11)")
    g.add_argument("--support", choices=("continuous", "discrete"), default="continuous",
                   help="continuous foundation (default, the paper's model) or discrete "
                   "supports at the sleeper bay, each on its own preload")
    g.add_argument("--beam", choices=("euler-bernoulli", "timoshenko"),
                   default="euler-bernoulli", help="rail beam (default euler-bernoulli; "
                   "timoshenko with --support discrete only)")
    g.add_argument("--bay-position", type=float, default=0.0, metavar="XI",
                   help="wheel 1 at x = XI d, 0 <= XI <= 1: 0 above a sleeper (default), 0.5 "
                   "mid-span (--support discrete)")
    if law:
        g.add_argument("--law", choices=("bilinear", "curve"), default=None,
                       help="support law (--support discrete): the per-support bilinear fits "
                       "(default) or the nonlinear curves")


def is_discrete(args):
    return getattr(args, "support", "continuous") == "discrete"


def check_bay_position_option(xi):
    """``--bay-position`` in [0, 1], refused in one line naming the option."""
    require(0.0 <= xi <= 1.0, f"--bay-position must be in [0, 1] (0 above a sleeper, 0.5 "
            f"mid-span), got {xi}")
    return xi


def check_discrete_options(args):
    """Refuse, in one line, a track-model option that does not go with ``--support``."""
    if is_discrete(args):
        check_bay_position_option(args.bay_position)
        require(not getattr(args, "homogeneous", False),
                "--homogeneous is for --support continuous (on discrete supports every "
                "support is linearised at its own preload)")
        return
    require(args.beam == "euler-bernoulli", "--beam timoshenko needs --support discrete (the "
            "continuous foundation is the paper's Euler-Bernoulli model)")
    require(args.bay_position == 0.0, "--bay-position needs --support discrete (a continuous "
            "foundation has no bays)")
    require(getattr(args, "law", None) is None, "--law needs --support discrete (the "
            "continuous model uses the bilinear fits)")


def discrete_support(args):
    """Check ``--support/--beam/--bay-position/--law``; True for ``--support discrete``."""
    check_discrete_options(args)
    return is_discrete(args)


def _what(args, p, law):
    return {"support": "discrete", "beam": args.beam, "bay_position": args.bay_position,
            "law": law, "pad": args.pad, "parameter_set": p.name,
            "parameter_digest": p.full_digest}


def equilibrium(args, p, positions, emit):
    """``equilibrium --support discrete`` (one wheel, or several with ``positions``)."""
    from ..track.discrete_equilibrium import discrete_equilibrium
    law = args.law or "bilinear"
    eq = discrete_equilibrium(p, args.pad, args.load, args.bay_position, args.beam, law,
                              positions)
    n = args.profile or PROFILE_POINTS
    require(np.isfinite(args.x_max) and args.x_max > 0, f"--x-max must be finite and > 0 m, "
            f"got {args.x_max}")
    x = np.linspace(eq.x_wheels.min() - args.x_max, eq.x_wheels.max() + args.x_max, n)
    doc = {**_what(args, p, law), "load": eq.load, "w0": float(eq.w0.max()),
           "supports": [{"x": s.x, "pad_force": s.pad_force, "pad_deflection": s.pad_deflection,
                         "pad_stiffness": s.pad_stiffness,
                         "ballast_stiffness": s.ballast_stiffness, "branch": s.branch}
                        for s in eq.supports],
           "supports_past_transition": eq.supports_past_transition,
           "profile": {"x": x.tolist(), "w": eq.displacement(x).tolist()},
           "unloaded_support": {"k_pad": eq.unloaded[0], "k_ballast": eq.unloaded[1]},
           "far_force": eq.far_force, "iterations": eq.iterations,
           "EI": p.EI, "m": p.m, "d": p.d}
    if positions is not None:
        doc["positions"] = np.asarray(positions).tolist()
        doc["wheels"] = [{"x": float(a), "w0": float(w)} for a, w in zip(eq.x_wheels, eq.w0)]
    lines = [f"pad {args.pad}, {args.beam} rail on discrete supports ({law} law), load "
             f"{eq.load:.6g} N per wheel"]
    lines += [f"wheel at x = {a:8.4f} m: w0 = {w * 1e3:.4f} mm"
              for a, w in zip(eq.x_wheels, eq.w0)]
    lines += [f"supports past the pad's transition: {eq.supports_past_transition}",
              f"{'x[m]':>8s} {'P[kN]':>8s} {'k_pad[MN/m]':>12s} {'k_ballast[MN/m]':>15s}  branch"]
    lines += [f"{s.x:8.3f} {s.pad_force / 1e3:8.3f} {s.pad_stiffness / 1e6:12.2f} "
              f"{s.ballast_stiffness / 1e6:15.2f}  {s.branch}" for s in eq.supports]
    emit(args, doc, "\n".join(lines))


def receptance(args, p, f, positions, emit, table, cplx):
    """``receptance --support discrete`` (point receptance, or the matrix of several wheels)."""
    import warnings
    from ..frequency.discrete import (VALID_BAND, discrete_receptance,
                                     discrete_receptance_matrix, pinned_pinned_frequency)
    from ..track.discrete_equilibrium import discrete_equilibrium
    law = args.law or "bilinear"
    damping = "undamped" if args.undamped else args.damping
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # said once below, on stderr and in the JSON
        if positions is None:
            eq = discrete_equilibrium(p, args.pad, args.load, args.bay_position, args.beam, law)
            r = discrete_receptance(p, args.pad, f, args.bay_position, args.beam, damping,
                                    law=law, equilibrium=eq)
            alpha = r.alpha
        else:
            r = discrete_receptance_matrix(p, args.pad, f, positions, args.bay_position,
                                           args.beam, damping, args.load, law)
            alpha = r.alpha
        try:
            f_pp = pinned_pinned_frequency(p, args.pad, args.beam, damping, args.load, law)
        except ParameterError:
            f_pp = None  # undamped rail: no finite peak
    outside = int(np.count_nonzero(r.outside))
    hi = VALID_BAND[1] if r.beam == "timoshenko" else 1500.0
    if outside:
        print(f"railtrack: warning: {outside} frequencies outside the discrete {r.beam} "
              f"model's range {VALID_BAND[0]:g}-{hi:g} Hz", file=sys.stderr)
    doc = {**_what(args, p, law), "f": r.f.tolist(), "load": r.load, "damping": damping,
           "eta_rail": r.eta_rail, "pinned_pinned_frequency": f_pp,
           "pad_factor": cplx(r.pad_factor), "ballast_factor": cplx(r.ballast_factor),
           "validity": {"band": [VALID_BAND[0], hi], "outside": outside}}
    if positions is None:
        doc["real"], doc["imag"] = alpha.real.tolist(), alpha.imag.tolist()
        mag_phase = [("abs", "m/N", np.abs(alpha)), ("phase", "deg", np.degrees(np.angle(alpha)))]
        return table(args, doc, [("f", "Hz", r.f), ("real", "m/N", alpha.real),
                                 ("imag", "m/N", alpha.imag)] + mag_phase,
                     [("f", "Hz", r.f)] + mag_phase)
    doc["positions"] = np.asarray(positions).tolist()
    doc["n_wheels"] = int(np.size(positions))
    doc["matrix"] = cplx(alpha)
    if alpha.shape[1] == 1:
        doc["real"], doc["imag"] = alpha[:, 0, 0].real.tolist(), alpha[:, 0, 0].imag.tolist()
    N = alpha.shape[1]
    head = "f Hz     " + "".join(f"  |a{j + 1}{k + 1}| m/N    " for j in range(N)
                                 for k in range(j, N))
    rows = [f"{fi:9.3f}" + "".join(f"  {abs(a[j, k]):13.6e}" for j in range(N)
                                    for k in range(j, N)) for fi, a in zip(r.f, alpha)]
    emit(args, doc, "\n".join([head] + rows))


def fit(args, p, emit, log):
    """``fit --support discrete``: the common-pole fits across the sleeper bay
    (``models/bay_fits/<pad>_<beam>.json``; ``--write``/``--refit`` as for the continuous
    fits, else the stored fit, checked for staleness)."""
    from ..resources import check_writable
    from ..statespace import bayfiles
    from ..track.parameters import PAD_NAMES
    require(args.bay_position == 0.0, "fit --support discrete: the fits cover the whole bay "
            "(leave out --bay-position)")
    beam = args.beam
    pads = PAD_NAMES if args.all else (args.pad,)
    if args.write:
        check_writable(bayfiles.bay_fits_dir(p), "fit folder")
        bayfiles.check_bay_fit_outputs(p, pads, beam)
    out = {}
    for pad in pads:
        if args.write or args.refit:
            fits, record = bayfiles.make_bay_fits(p, pad, beam, progress=log)
            doc = bayfiles.bay_fit_document(p, pad, beam, fits, record)
            if args.write:
                log(f"wrote {bayfiles.write_bay_fits(p, doc)}")
        else:
            doc = bayfiles.read_bay_fits(p, pad, beam)
        chk = doc["check"]
        out[pad] = {k: doc[k] for k in ("A", "B", "C", "order", "knots_xi", "knots_u",
                                        "static_deflection", "pinned_pinned_frequency",
                                        "switches", "poles", "static_load", "bay", "beam",
                                        "support", "parameter_digest", "bay_digest")}
        out[pad].update({"D": 0.0, "max_rel_error_band": chk["worst_rel_error"],
                         "max_rel_error_6_700": chk["max_rel_error_6_700"],
                         "band": chk["accuracy_band"],
                         "passive": all(chk["knot_passive"]) and chk["random"]["all_passive"]})
    text = "\n".join(f"{k}: discrete {d['beam']}, order {d['order']}, {len(d['knots_xi'])} bay "
                     f"knots, max rel error {d['max_rel_error_band'] * 100:.3f} % "
                     f"({d['band'][0]:g}-{d['band'][1]:g} Hz), passive {d['passive']}"
                     for k, d in out.items())
    emit(args, out[pads[0]] if len(pads) == 1 else out, text)
