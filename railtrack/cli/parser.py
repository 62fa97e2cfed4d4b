"""The argparse parser of ``railtrack``: every subcommand, option, default and help text
(the command reference, docs/reference/cli.md, is generated from it)."""
import argparse

from .. import __version__

__all__ = ["CONVENTIONS", "DESCRIPTION", "build_parser", "add_load_option"]

DESCRIPTION = "Command line ``railtrack``: a thin layer over the library."
"""The parser's description (the first line of :mod:`railtrack.cli`'s docstring)."""
CONVENTIONS = (
    "Units: SI (N, m, s, kg), frequencies in Hz. Signs: displacements and forces positive "
    "downward, along the wheel load; roughness positive where it compresses the contact. "
    "Harmonic time dependence exp(+i omega t): a damped receptance has Im <= 0. "
    "Complex arrays in JSON are {\"real\": [...], \"imag\": [...]}.")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        self.exit(2, f"railtrack: error: {message}\n")


def _coupling_options(c, step_help):
    """``--step --scheme --tolerance --fmu`` of simulate, compare and demo."""
    from ..timedomain.stepmap import SCHEMES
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
    from ..frequency.roughness import NAMED_SPECTRA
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
    from . import discrete, loads, physics, spectra, wheels
    from .build import cmd_build_fmu
    from .fit import cmd_fit
    from .physics import (cmd_calibrate, cmd_calibrate_causal, cmd_characteristics,
                          cmd_equilibrium, cmd_figures, cmd_frf, cmd_receptance, cmd_spectrum)
    from .study import cmd_study
    from .timedomain import cmd_compare, cmd_demo, cmd_simulate
    from ..track.damping import LAWS
    parser = _Parser(prog="railtrack", description=DESCRIPTION,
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
    discrete.add_discrete_options(c)
    wheels.add_wheel_options(c, wheels.equilibrium)
    c = command("receptance", cmd_receptance, "Rail receptance at the load point (m/N).",
                pad=True, damping=True, grid=True, csv=True)
    c.add_argument("--homogeneous", action="store_true",
                   help="inner zone's stiffnesses everywhere (homogeneous two-layer track)")
    c.add_argument("--undamped", action="store_true", help="no damping in either layer")
    add_load_option(c)
    discrete.add_discrete_options(c)
    wheels.add_wheel_options(c, wheels.receptance)
    c = command("frf", cmd_frf, "Wheel, rail and contact-force FRFs per metre of roughness.",
                pad=True, damping=True, grid=True, csv=True)
    add_load_option(c)
    wheels.add_wheel_options(c, wheels.frf, speed=True)
    spectra.add_track_options(c, spectra.frf)
    c = command("spectrum", cmd_spectrum,
                "1/3-octave bands of wheel and rail vibration velocity and contact force: rms "
                "(m/s, N) and levels (dB re 1e-9 m/s, 1e-6 N) at nominal band labels.",
                pad=True, damping=True, csv=True)
    add_load_option(c)
    wheels.add_wheel_options(c, wheels.spectrum)
    c.add_argument("--speed", type=float, help="running speed, km/h (default: parameter set)")
    _roughness_psd_options(c)
    spectra.add_track_options(c, spectra.spectrum)
    c = command("decay-rate", physics.cmd_decay_rate,
                "EN 15461 track decay rate (dB/m) per 1/3-octave band 100 Hz-5 kHz, from "
                "transfer receptances to the standard's 29 positions.", damping=True,
                csv=True)
    physics.add_decay_rate_options(c)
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
    discrete.add_discrete_options(c, law=False)  # discrete: models/bay_fits/
    wheels.add_wheel_options(c, wheels.fit)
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
    loads.add_load_follow_options(c)
    wheels.add_wheel_options(c, wheels.simulate)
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
    loads.add_filter_option(c)
    wheels.add_wheel_options(c, wheels.compare)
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
    c.add_argument("--rolling", action="store_true", help="instead: the contact force's "
                   "spectrum on a smooth rail, wheel rolling over discrete supports, the "
                   "three pads at 80 and 160 km/h (Timoshenko bay FMUs; needs fmpy), shown "
                   "in the README")
    c = command("build-fmu", cmd_build_fmu, "Build RailTrack.fmu (PythonFMU), "
                "RailTrackNative.fmu (C, FMI 2.0) and RailTrackNative3.fmu (C, FMI 3.0).",
                needs=("fmpy", "pythonfmu"))
    c.add_argument("--out", help="output folder (default fmu_build/ in a source tree, else "
                   "the user's cache folder; several wheels: its subfolder bogie_<layout>)")
    c.add_argument("--model-exchange-load-filter", action="store_true",
                   help="one wheel: the native FMUs' model exchange also runs the "
                   "load-following model (load_filter_frequency > 0): every load-grid fit's "
                   "states (about 700) and the filter's become continuous states, which a "
                   "host's integrator carries also for the fixed-load model (default: model "
                   "exchange has the blend's states only and refuses the filter)")
    wheels.add_wheel_options(c, wheels.build_fmu)
    _bay_options(c, "RailTrackBay.fmu, RailTrackBayNative.fmu, RailTrackBayNative3.fmu from "
                 "models/bay_fits (default folder fmu_build/discrete_<beam>)")
    return parser


def _bay_options(c, what):
    """``--support`` and ``--beam`` of the rolling-wheel commands (railtrack.cli.rolling)."""
    c.add_argument("--support", choices=("continuous", "discrete"), default="continuous",
                   help=f"continuous foundation (default) or discrete sleepers: {what}")
    c.add_argument("--beam", choices=("euler-bernoulli", "timoshenko"),
                   help="rail beam of --support discrete (default euler-bernoulli)")
