"""Build the track FMU: ``python build_fmu.py --out DIR`` writes ``DIR/RailTrack.fmu``.

The default folder is ``fmu_build/`` (ignored by git). The FMU embeds the precomputed
fits of ``models/fits``; a stale fit (parameter set changed since) is an error: run
``railtrack fit --all --write`` first.
"""
import argparse
import sys

from railtrack.errors import RailtrackError
from railtrack.fmu import DEFAULT_OUT, build_fmu


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="output folder")
    parser.add_argument("--params", help="parameter file (default models/uic60_cfr.toml)")
    args = parser.parse_args(argv)
    try:
        print(build_fmu(args.out, args.params))
    except RailtrackError as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
