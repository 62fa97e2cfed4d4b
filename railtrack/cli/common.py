"""The options that commands of several groups read: the parameter set (``--params``), the
frequency grid (``--fmin --fmax --n --log``), ``--speed``, the roughness PSD
(``--roughness-spectrum``, ``--roughness-levels``), ``--seed``, the number of time steps
of a run, and the progress bar; with the limits that bound them."""
import importlib.util
import sys

import numpy as np

from ..errors import ParameterError, integer, positive, require
from .checks import MAX_SPEED_KMH, levels_cover

__all__ = ["MAX_FREQUENCIES", "MAX_PROFILE", "MAX_STEPS", "MAX_SEED", "checked_seed",
           "run_steps", "frequency_grid", "params_of", "speed_of", "progress_bar",
           "roughness_psd"]

MAX_FREQUENCIES = 100_000
"""Largest ``--n``: 0.01 Hz steps over 1 kHz; the JSON of 10⁵ complex values is ~5 MB."""
MAX_PROFILE = 100_000
"""Largest ``equilibrium --profile``: 0.05 mm spacing over 5 m, ~4 MB of JSON."""
MAX_STEPS = 10_000_000
"""Largest number of time steps of a run (duration / step): 8 columns of 10⁷ doubles are
0.6 GB in memory and ~1.5 GB of CSV."""
MAX_SEED = 2 ** 32 - 1


def checked_seed(args):
    return integer("--seed", args.seed, 0, MAX_SEED)


def run_steps(duration, step, what="--duration"):
    """Number of communication steps of a run, bounded by :data:`MAX_STEPS`."""
    n = positive(what, duration, "s") / positive("--step", step, "s")
    require(n <= MAX_STEPS, f"{what} / --step asks for {n:.3g} steps; at most {MAX_STEPS} "
            "(memory and output size): shorten the run or take a longer step")
    return int(round(n))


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


def params_of(args):
    from ..track.parameters import load_parameters
    return load_parameters(args.params)


def speed_of(args, p):
    """``--speed`` (km/h) in m/s; the parameter set's speed when not given."""
    if args.speed is None:
        return p.speed
    positive("--speed", args.speed, "km/h")
    require(args.speed <= MAX_SPEED_KMH, f"--speed must be at most {MAX_SPEED_KMH:g} km/h "
            f"(beyond any train; the model is not meant for more), got {args.speed:g}")
    return args.speed / 3.6


def progress_bar(args, total, desc):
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


def roughness_psd(args, p, speed=None, band=None):
    """Roughness PSD of ``--roughness-spectrum NAME`` / ``--roughness-levels FILE`` (default:
    the parameter set's), and its JSON description (``roughness_source``). With ``speed``
    (m/s) and ``band`` ``(f_lo, f_hi)`` (Hz) a levels table must cover some of the
    wavelengths ``speed / f`` used (refused otherwise; a partial cover is warned)."""
    from ..frequency.roughness import describe, named_spectrum, read_levels_csv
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
