"""Ctrl-C noted for the whole command: :func:`noted` installs a SIGINT handler that raises
``KeyboardInterrupt`` as Python's own does and also remembers the signal, so that an
interrupt a library swallowed still ends the command (:func:`pending`).

Why: Ctrl-C inside a C extension's import surfaces as an ImportError, and libraries that
treat an ImportError as 'optional part missing' (scipy does, while it is imported) drop it:
a SIGINT 0.2 s into a loaded ``simulate`` was lost and the 600 s run went on to the end.
:class:`railtrack.cli.checks.Deferred` honours a pending interrupt when it is entered and
between steps; :func:`railtrack.cli.main` after parsing the command line. Nothing heavy is
imported here (it runs before the parser's imports).
"""
import contextlib
import signal
import threading

__all__ = ["noted", "pending", "note"]

_STATE = {"hit": False}


def note():
    """Remember an interrupt (a handler that defers it, :class:`~railtrack.cli.checks.Deferred`)."""
    _STATE["hit"] = True


def pending():
    """Whether SIGINT arrived since :func:`noted` was entered."""
    return _STATE["hit"]


def _raise(signum, frame):
    note()
    raise KeyboardInterrupt


@contextlib.contextmanager
def noted():
    """The command's SIGINT handler (main thread only); the previous one is put back."""
    _STATE["hit"] = False
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old if old is not None else signal.default_int_handler)
