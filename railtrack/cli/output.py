"""What the commands print: ``--json`` (one JSON document on stdout), ``--csv`` or an
aligned text table (:func:`table`), progress and logs on stderr (:func:`log`).

While a command runs, :func:`railtrack.cli.main` sends everything else that prints to
stdout (an FMU's log messages through fmpy's logger) to stderr; the command's result goes
to ``args.stdout``, the stdout it started with."""
import json
import sys

import numpy as np

__all__ = ["cplx", "emit", "log", "table"]


def cplx(z):
    """JSON form of a complex array."""
    z = np.asarray(z, dtype=complex)
    return {"real": z.real.tolist(), "imag": z.imag.tolist()}


def _stdout(args):
    return getattr(args, "stdout", None) or sys.stdout


def emit(args, doc, text=None):
    """Print ``doc`` as JSON with ``--json``, else ``text`` (or an indented JSON dump)."""
    out = _stdout(args)
    if args.json:
        json.dump(doc, out, allow_nan=False)
        out.write("\n")
    else:
        print(text if text is not None else json.dumps(doc, indent=1), file=out)


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def table(args, doc, columns, text_columns=None, comment=None):
    """Print a table: CSV with ``--csv``, JSON ``doc`` with ``--json``, else aligned text.

    ``columns`` is a list of ``(name, unit, values)``, each ``values`` of shape (n,); the
    header cells are ``name[unit]`` (no spaces, so that the text table splits on
    whitespace like the CSV on commas). ``text_columns`` (default ``columns``) are the
    columns of the text table. ``comment`` is a ``# ...`` line above the text table only
    (the CSV stays a plain table that loads into a data frame; the JSON carries the same).
    """
    if args.json:
        return emit(args, doc)
    cols = columns if args.csv else (text_columns or columns)
    head = [f"{name}[{unit.replace(' ', '_')}]" for name, unit, _ in cols]
    data = np.column_stack([np.asarray(v, dtype=float) for _, _, v in cols])
    if args.csv:
        lines = [",".join(head)] + [",".join(f"{x:.10g}" for x in row) for row in data]
    else:
        width = [max(len(h), 13) for h in head]
        lines = ["  ".join(h.rjust(w) for h, w in zip(head, width))] + [
            "  ".join(f"{x:{w}.6g}" for x, w in zip(row, width)) for row in data]
        if comment:
            lines.insert(0, f"# {comment}")
    print("\n".join(lines), file=_stdout(args))
