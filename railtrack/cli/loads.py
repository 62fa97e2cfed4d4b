"""``simulate`` and ``compare`` options for loads that follow the vehicle (issue 23 item 3):
``--load-filter-frequency HZ`` (the FMU's load-following model; 0, the default, is today's
fixed-load model) and ``--load-profile FILE.csv`` (the static wheel load along the run,
:mod:`railtrack.timedomain.loadprofile`; ``compare``: against the frequency domain at its
mean load and the equilibrium along it, :func:`railtrack.timedomain.compare.compare_random`)."""
from ..errors import ParameterError

__all__ = ["add_load_follow_options", "add_filter_option", "filter_of", "load_follow",
           "run_with_profile", "profile_meta"]

FILTER_MAX = 20.0  # Hz: the FMUs' load_filter_frequency max


def add_load_follow_options(c):
    c.add_argument("--load-filter-frequency", type=float, metavar="HZ",
                   help="corner frequency of the track FMU's load filter, Hz, 0 to 20 "
                   "(default 0: the track linearised about the static load throughout; > 0: "
                   "the load-following model, which tracks slow load changes)")
    c.add_argument("--load-profile", metavar="FILE.csv", help=PROFILE_HELP +
                   "; adds the CSV column wheel_load")


PROFILE_HELP = ("static wheel load along the run, CSV with header time,load (s, N; linear "
                "between rows, held after the last): the load a host's vehicle model passes, "
                "e.g. a curve; the run starts in equilibrium under its first load")


def add_filter_option(c):
    """``compare --load-filter-frequency HZ --load-profile FILE.csv``."""
    c.add_argument("--load-filter-frequency", type=float, metavar="HZ",
                   help="corner frequency of the track FMU's load filter, Hz, 0 to 20 "
                   "(default 0: the fixed-load model; > 0: the load-following model, "
                   "compared with the frequency domain at --load)")
    c.add_argument("--load-profile", metavar="FILE.csv", help=PROFILE_HELP + " (one wheel); "
                   "the frequency domain is at its time-weighted mean over the analysed "
                   "window, and the JSON adds static_curve: the rail level against "
                   "equilibrium along the profile")


def filter_of(args):
    """``--load-filter-frequency`` (Hz; None when not given), checked."""
    f_c = getattr(args, "load_filter_frequency", None)
    if f_c is not None and not 0.0 <= f_c <= FILTER_MAX:
        raise ParameterError(f"--load-filter-frequency must be 0 to {FILTER_MAX:g} Hz, got "
                             f"{f_c:g}")
    return f_c


def load_follow(args):
    """``(profile or None, filter Hz, start load or None)`` of the options, checked; refuses
    what they cannot be combined with."""
    from ..timedomain.loadprofile import read_load_profile
    f_c = filter_of(args)
    path = getattr(args, "load_profile", None)
    if f_c is None and path is None:
        return None, 0.0, None
    f_c = 0.0 if f_c is None else float(f_c)
    if getattr(args, "in_process", False):
        raise ParameterError("--load-filter-frequency and --load-profile need the track FMU: "
                             "leave out --in-process")
    if path is None:
        return None, f_c, None
    if args.load is not None:
        raise ParameterError("--load with --load-profile: the static load is the profile's "
                             "(its first row starts the run)")
    prof = read_load_profile(path)
    return prof, f_c, float(prof.load[0, 0])


def run_with_profile(track, p, rough, profile, args, progress, ramp):
    """The coupled run under ``profile`` (``simulate``'s arguments)."""
    from ..timedomain.loadprofile import simulate_with_profile
    return simulate_with_profile(track, p, rough, profile, args.duration, args.step,
                                 ramp=ramp, scheme=args.scheme, progress=progress,
                                 output_interval=args.output_interval,
                                 tolerance=args.tolerance)


def profile_meta(profile, f_c, run):
    """Sidecar keys of the options (and the ``wheel_load`` column's unit)."""
    meta = {"load_filter_frequency": f_c}
    if profile is not None:
        meta["load_profile"] = run.meta["load_profile"]
    return meta
