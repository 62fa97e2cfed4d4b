"""``simulate`` and ``compare`` options for loads that follow the vehicle (issue 23 item 3):
``--load-filter-frequency HZ`` (the FMU's load-following model; 0, the default, is today's
fixed-load model) and ``--load-profile FILE.csv`` (the static wheel load along the run,
:mod:`railtrack.timedomain.loadprofile`; ``compare``: against the frequency domain at its
mean load and the equilibrium along it, :func:`railtrack.timedomain.compare.compare_random`,
several wheels :func:`~railtrack.timedomain.compare.compare_random_wheels`)."""
from ..errors import ParameterError

__all__ = ["add_load_follow_options", "add_filter_option", "filter_of", "load_follow",
           "run_with_profile", "profile_meta", "wheels_load_follow", "open_wheels_track"]

FILTER_MAX = 20.0  # Hz: the FMUs' load_filter_frequency max


def add_load_follow_options(c):
    c.add_argument("--load-filter-frequency", type=float, metavar="HZ",
                   help="corner frequency of the track FMU's load filter, Hz, 0 to 20 "
                   "(default 0: the track linearised about the static load throughout; > 0: "
                   "the load-following model, which tracks slow load changes)")
    c.add_argument("--load-profile", metavar="FILE.csv", help=PROFILE_HELP + WHEELS_HELP +
                   "; adds the CSV column wheel_load (wheel_load_J with several wheels)")


PROFILE_HELP = ("static wheel load along the run, CSV with header time,load (s, N; linear "
                "between rows, held after the last): the load a host's vehicle model passes, "
                "e.g. a curve; the run starts in equilibrium under its first load")
WHEELS_HELP = ("; several wheels (--wheels N): time,load_1,...,load_N, one column per wheel, "
               "or time,load for the same load on every wheel")


def add_filter_option(c):
    """``compare --load-filter-frequency HZ --load-profile FILE.csv``."""
    c.add_argument("--load-filter-frequency", type=float, metavar="HZ",
                   help="corner frequency of the track FMU's load filter, Hz, 0 to 20 "
                   "(default 0: the fixed-load model; > 0: the load-following model, "
                   "compared with the frequency domain at --load)")
    c.add_argument("--load-profile", metavar="FILE.csv", help=PROFILE_HELP + " (one wheel); "
                   "the frequency domain is at its time-weighted mean over the analysed "
                   "window, and the JSON adds static_curve: the rail level against "
                   "equilibrium along the profile" + WHEELS_HELP + "; the frequency domain "
                   "is the bogie's at one common load, the mean of the wheels' means, and "
                   "static_curve has each wheel's rail level against the equilibrium under "
                   "all the wheels' loads")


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


def wheels_load_follow(args, n_wheels):
    """``simulate``/``compare --wheels N``: ``(profile or None, filter Hz)`` of the options,
    checked."""
    from ..timedomain.loadprofile import read_load_profile
    f_c = filter_of(args)
    f_c = 0.0 if f_c is None else float(f_c)
    path = getattr(args, "load_profile", None)
    if path is None:
        return None, f_c
    if args.load is not None:
        raise ParameterError("--load with --load-profile: the static loads are the profile's "
                             "(its first row starts the run)")
    return read_load_profile(path, n_wheels), f_c


def open_wheels_track(p, resolve, pad, profile, f_c):
    """The multi-port track FMU at the profile's start loads (``static_load[j]``, the
    common ``static_load`` at their mean) with ``load_filter_frequency`` ``f_c``; the FMU's
    refusal of the start loads as a :class:`ParameterError` naming ``--load-profile``."""
    import numpy as np

    from ..errors import RailtrackError
    from ..timedomain.cosim import open_track_fmu
    if profile is None:
        return open_track_fmu(p, resolve, pad, load_filter_frequency=f_c or None)
    start = profile.load[0]
    try:
        return open_track_fmu(p, resolve, pad, static_load=float(np.mean(start)),
                              load_filter_frequency=f_c or None, wheel_loads=start)
    except RailtrackError as exc:
        loads = ", ".join(f"{F:g}" for F in start)
        raise ParameterError(
            f"--load-profile {profile.source}: the multi-port FMU refused the start loads "
            f"static_load[j] = {loads} N (mean {np.mean(start):g} N; it serves per-wheel loads "
            f"within ±25 % of their mean and within its static_load range): "
            f"{str(exc).splitlines()[0]}") from None
