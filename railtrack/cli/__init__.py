"""Command line ``railtrack``: a thin layer over the library.

Units are SI (N, m, s, kg); frequencies given to and printed for users are in Hz.
Displacements and forces are positive downward (along the wheel load); harmonic time
dependence is ``exp(+i ω t)``, so a damped passive receptance has ``Im α <= 0``.
With ``--json`` exactly one JSON document goes to stdout; progress and logs go to stderr;
``--csv`` (``receptance``, ``frf``, ``spectrum``) prints a CSV table instead, header
``name[unit]``, one row per frequency or band. Errors: one line on stderr, exit status 2.
A command whose optional packages are missing says which extra to install (exit 2).

The package, one module per command group, lowest first (a module imports only modules
above it in this list; ``tests/test_layout.py`` checks it):

- :mod:`~railtrack.cli.interrupts`: Ctrl-C noted for the whole command;
- :mod:`~railtrack.cli.output`: ``emit``, ``table``, ``cplx``, ``log`` (stdout and stderr);
- :mod:`~railtrack.cli.checks`: provenance, warnings, refusals shared by the commands;
- :mod:`~railtrack.cli.common`: the options every group reads (parameter set, frequency
  grid, speed, roughness PSD, seed, number of steps, progress bar);
- :mod:`~railtrack.cli.runs`: what the time-domain runs share (roughness source, chosen
  step, the table and its sidecar);
- :mod:`~railtrack.cli.discrete`, :mod:`~railtrack.cli.spectra`: the discrete-support and
  Timoshenko track options and variants;
- :mod:`~railtrack.cli.physics`: ``characteristics``, ``equilibrium``, ``receptance``,
  ``frf``, ``spectrum``, ``decay-rate``, ``calibrate``, ``calibrate-causal``, ``figures``;
- :mod:`~railtrack.cli.fit`: ``fit``;
- :mod:`~railtrack.cli.rolling`, :mod:`~railtrack.cli.timedomain`: ``simulate``,
  ``compare``, ``demo`` (rolling: over discrete sleepers);
- :mod:`~railtrack.cli.wheels`: the several-wheels variants of the commands;
- :mod:`~railtrack.cli.study`: ``study``; :mod:`~railtrack.cli.build`: ``build-fmu``;
- :mod:`~railtrack.cli.parser`: the argparse parser; this module: :func:`main`.
"""
import contextlib
import importlib.util
import sys

from . import interrupts
from ..errors import RailtrackError
from ..extras import missing_extra_message, need
from .parser import build_parser  # noqa: F401 (railtrack.cli.build_parser, as before)

__all__ = ["main"]


def _check_extras(args):
    """Refuse, before any work, a command whose optional packages are not installed."""
    needs = set(args.needs)
    if getattr(args, "in_process", False):
        needs.discard("fmpy")  # the fitted model stepped in this process
    if getattr(args, "serial", False):
        needs.discard("distributed")
    for module in sorted(needs):
        if importlib.util.find_spec(module) is None:
            need(module, f"'railtrack {args.command}'")  # raises MissingExtraError


def _by_ctrl_c(exc):
    """Whether ``exc`` or an exception in its chain is a KeyboardInterrupt: Ctrl-C inside a C
    extension's import surfaces as an ImportError, possibly a few links down."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def main(argv=None):
    with interrupts.noted():  # Ctrl-C honoured even where a library swallowed it
        return _main(argv)


def _main(argv):
    try:  # the parser imports the option tables of several layers
        parser = build_parser()
        args = parser.parse_args(argv)
    except (KeyboardInterrupt, ImportError) as exc:
        if not _by_ctrl_c(exc):
            raise
        print("railtrack: interrupted", file=sys.stderr)
        return 130
    if interrupts.pending():  # during the parser's imports, dropped by one of them
        print("railtrack: interrupted", file=sys.stderr)
        return 130
    try:
        _check_extras(args)
        # the result on stdout, nothing else: what else prints there while the command runs
        # (an FMU's log messages through fmpy's default logger) goes to stderr
        args.stdout = sys.stdout
        with contextlib.redirect_stdout(sys.stderr):
            status = args.func(args)
    except RailtrackError as exc:
        print(f"railtrack: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:  # a lazy import of an optional package, found late
        msg = missing_extra_message(exc, f"'railtrack {args.command}'")
        if msg is None:
            raise
        print(f"railtrack: error: {msg}", file=sys.stderr)
        return 2
    except ImportError as exc:  # Ctrl-C inside a C extension's import surfaces as this
        if not _by_ctrl_c(exc):
            raise
        print("railtrack: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a pager or head that closed early
        sys.stderr.close()
        return 0
    except OSError as exc:  # a full disk, a file size limit, a vanished folder, ...
        where = f" {exc.filename}" if exc.filename else ""
        print(f"railtrack: error: cannot write or read{where}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("railtrack: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)

