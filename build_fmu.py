"""Build the track FMUs: ``python build_fmu.py --out DIR`` writes ``DIR/RailTrack.fmu``
(PythonFMU), ``DIR/RailTrackNative.fmu`` (C, FMI 2.0) and ``DIR/RailTrackNative3.fmu``
(C, FMI 3.0), the same as ``railtrack build-fmu --out DIR``.

The default folder is ``fmu_build/`` (ignored by git). The FMUs embed the precomputed
fits of ``models/fits``; a stale fit (parameter set changed since) is an error: run
``railtrack fit --all --write`` first. The native FMUs need a C compiler (``cc``).
"""
import argparse
import sys

from railtrack.errors import RailtrackError
from railtrack.fmu.build import DEFAULT_OUT, build_fmus


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", help=f"output folder (default {DEFAULT_OUT}; several wheels: "
                        "its subfolder bogie_<layout>)")
    parser.add_argument("--wheels", type=int, help="number of wheels N (multi-port FMU)")
    parser.add_argument("--spacing", type=float, help="distance between the wheels, m")
    parser.add_argument("--positions", help="wheel positions X1,X2,... in m, instead")
    parser.add_argument("--params", help="parameter file (default models/uic60_cfr.toml)")
    args = parser.parse_args(argv)
    try:
        x = None
        if args.wheels is not None or args.spacing is not None or args.positions is not None:
            from railtrack.frequency.multiwheel import wheel_positions
            x = wheel_positions(args.wheels, args.spacing, None if args.positions is None
                                else args.positions.split(","))
        from railtrack.cli.checks import check_fmu_outputs
        from railtrack.fmu.build import default_out
        positions = x if x is not None and x.size > 1 else None
        check_fmu_outputs(args.out if args.out is not None else default_out(positions))
        for path in build_fmus(args.out, args.params, positions=positions).values():
            print(path)
    except RailtrackError as exc:
        print(f"build_fmu: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
