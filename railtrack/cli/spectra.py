"""Command-line FRFs and band spectra on any track model (``--support continuous|discrete``,
``--beam euler-bernoulli|timoshenko``, ``--bay-position XI`` or ``--bay-average``).

:func:`add_track_options` adds the options to ``frf`` and ``spectrum`` and routes the command
here when one of them is given; without them the command runs as before (every landed
number unchanged). ``decay-rate`` (:mod:`railtrack.cli.physics`) reads its track model with
:func:`track_model`. README, "Discrete supports: FRFs, spectra, decay rate".
"""
import numpy as np

from ..errors import ParameterError, require
from .common import frequency_grid, params_of, roughness_psd, speed_of
from .output import cplx, log, table

__all__ = ["add_track_options", "track_model", "say_warnings", "frf", "frf_columns",
           "spectrum"]


def add_track_options(c, run):
    """Add ``--support --beam --bay-position --law --bay-average`` to subparser ``c``;
    ``run(args)`` serves ``--support discrete``, the command as before the rest."""
    from .discrete import add_discrete_options
    add_discrete_options(c)
    c.add_argument("--bay-average", action="store_true",
                   help="average over the bay (a rolling wheel meets every position; "
                   "--support discrete): the mean of |H|^2 over XI (spectrum: of the PSDs), "
                   "instead of one --bay-position")
    previous = c.get_default("func")

    def route(args):
        from .discrete import check_discrete_options, is_discrete
        check_discrete_options(args)
        require(not args.bay_average or is_discrete(args), "--bay-average needs --support "
                "discrete (a continuous foundation has no bays)")
        if not is_discrete(args):
            return previous(args)
        if any(getattr(args, k, None) is not None for k in ("wheels", "spacing", "positions")):
            raise ParameterError("--support discrete with several wheels is not available for "
                                 "frf and spectrum; use one wheel")
        require(not (args.bay_average and args.bay_position != 0.0),
                "give --bay-position XI or --bay-average, not both")
        return run(args)

    c.set_defaults(func=route)
    return c


def track_model(args, bay_default=0.0):
    from .discrete import check_bay_position_option
    from ..frequency.track_models import TrackModel
    xi = bay_default if args.bay_position is None else check_bay_position_option(args.bay_position)
    return TrackModel(args.support, args.beam, xi, args.law or "bilinear")


def say_warnings(args, warnings):
    """Warnings on stderr too, unless they are in the JSON document."""
    if not args.json:
        for w in warnings:
            log(f"railtrack: warning: {w}")


def _model_doc(args, p, model, average):
    doc = {**model.describe(), "bay_average": average.describe() if average else None}
    if average:
        doc["bay_position"] = None  # averaged over the bay
    doc["load"] = p.load if args.load is None else args.load
    return doc


def frf(args):
    from ..frequency.discrete_spectra import FRF_KEYS, bay_averaged_frfs, track_model_frfs
    p = params_of(args)
    model = track_model(args)
    f = frequency_grid(args)
    rms, avg = None, None
    if args.bay_average:
        h, rms, avg = bay_averaged_frfs(p, args.pad, f, model, args.damping, args.load)
    else:
        h = track_model_frfs(p, args.pad, f, model, args.damping, args.load)
    from ..frequency.track_models import validity_warnings
    warnings = validity_warnings(model, f.max())
    if avg is not None and not avg.converged:
        warnings.append(f"bay average not settled within 0.02 dB at every frequency after "
                        f"{avg.xi.size} positions (last change {avg.change_db:.3g} dB)")
    doc = {"f": h.f.tolist(), **{k: cplx(getattr(h, k)) for k in FRF_KEYS},
           "wheel_mass": h.wheel_mass, "contact_stiffness": h.contact_stiffness,
           "eta_contact": h.eta_contact, "damping": args.damping, "pad": args.pad,
           **_model_doc(args, p, model, avg), "warnings": warnings}
    if rms is not None:
        doc["bay_rms"] = {k: v.tolist() for k, v in rms.items()}
    csv, text = frf_columns(h, rms)
    say_warnings(args, warnings)
    table(args, doc, csv, text)


def frf_columns(h, rms=None):
    """The CSV and text columns of ``frf`` (:func:`railtrack.cli.output.table`): per FRF of
    ``h`` its real and imaginary parts and magnitude (CSV), its magnitude (text), each
    followed by its bay rms from ``rms`` when given."""
    units = {"contact_force": "N/m", "wheel_displacement": "m/m", "rail_displacement": "m/m"}
    csv, text = [("f", "Hz", h.f)], [("f", "Hz", h.f)]
    for key, unit in units.items():
        z = getattr(h, key)
        text += [(f"{key}_abs", unit, np.abs(z))]
        csv += [(f"{key}_real", unit, z.real), (f"{key}_imag", unit, z.imag), text[-1]]
        if rms is not None:
            text += [(f"{key}_bay_rms", unit, rms[key])]
            csv += [text[-1]]
    return csv, text


def spectrum(args):
    from ..frequency.discrete_spectra import track_model_spectra
    from ..frequency.spectra import LEVEL_UNITS, UNITS
    p = params_of(args)
    speed = speed_of(args, p)
    psd, rdoc = roughness_psd(args, p)
    model = track_model(args)
    s = track_model_spectra(p, args.pad, model, args.damping, speed_ms=speed, psd=psd,
                            load=args.load, bay_average=args.bay_average)
    levels = s.levels()
    names = ("wheel_velocity", "rail_velocity", "contact_force")
    doc = {"band_centre": s.band_centre.tolist(), "band_nominal": s.band_nominal.tolist(),
           **{f"{n}_rms": getattr(s, f"{n}_rms").tolist() for n in names},
           "roughness_rms": s.roughness_rms.tolist(),
           **{k: v.tolist() for k, v in levels.items()},
           "units": {**{f"{n}_rms": UNITS[f"{n}_rms"] for n in names}, "roughness_rms": "m",
                     **LEVEL_UNITS, "band_centre": "Hz", "band_nominal": "Hz", "speed": "m/s"},
           "speed": speed, "speed_kmh": speed * 3.6, "damping": args.damping, "pad": args.pad,
           "roughness_source": rdoc, **_model_doc(args, p, model, s.bay_average),
           "warnings": list(s.warnings)}
    say_warnings(args, s.warnings)
    bands = [("band_nominal", "Hz", s.band_nominal), ("band_centre", "Hz", s.band_centre)]
    table(args, doc, bands + [(f"{n}_rms", UNITS[f"{n}_rms"], getattr(s, f"{n}_rms"))
                              for n in names]
          + [(f"{n}_level", LEVEL_UNITS[f"{n}_level"], levels[f"{n}_level"]) for n in names],
          comment=f"roughness: {rdoc['name']}; {_summary(model, s.bay_average)}")


def _summary(model, average):
    where = (f"bay average over {average.xi.size} positions" if average
             else f"wheel at bay position {model.bay_position:g}")
    return f"{model.support} support, {model.beam} rail, {where}"
