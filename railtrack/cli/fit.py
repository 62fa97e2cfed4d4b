"""``fit``: the state-space fits of the causal rail receptance (``models/fits``, with
``--all --write`` also the load-grid fits and the stored multi-wheel fits); the
discrete-support fits are in :mod:`railtrack.cli.discrete`, the several-wheels fit in
:mod:`railtrack.cli.wheels`."""
from ..errors import ParameterError
from .common import params_of
from .output import emit, log

__all__ = ["cmd_fit"]


def cmd_fit(args):
    from ..statespace.fits import check_fit_outputs, fit_document, fits_dir, load_fit, make_fit, write_fit
    from ..resources import check_writable
    from ..track.parameters import PAD_NAMES
    p = params_of(args)
    if getattr(args, "load_grid", False):
        raise ParameterError("fit --load-grid is for several wheels (--wheels/--positions); "
                             "one wheel's load grids are written by 'fit --all --write'")
    if not args.all and not args.pad:
        raise ParameterError("fit: give --pad soft|medium|stiff or --all")
    from .discrete import check_discrete_options, fit as fit_discrete, is_discrete
    check_discrete_options(args)
    if is_discrete(args):
        return fit_discrete(args, p, emit, log)
    if args.write:
        check_writable(fits_dir(p), "fit folder")
    pads = PAD_NAMES if args.all else (args.pad,)
    from ..errors import StaleFitError
    from ..statespace.loadfits import (check_load_fits_outputs, load_fit_document, make_load_fits,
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
        from ..statespace.fits import bogie_fit_document, make_bogie_fit, stored_bogie_layouts, \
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
