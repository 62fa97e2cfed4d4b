"""Study throughput: samples per second with 1 and 2 Dask workers, and the scaling ratio.

    python benchmarks/bench_study.py [N]
"""
import sys
import tempfile
import time
from pathlib import Path

from railtrack.study import StudySettings, run_study
from railtrack.track.parameters import load_parameters


def rate(params, n, workers, folder):
    t = time.perf_counter()
    run_study(params, n, Path(folder) / f"w{workers}.csv", StudySettings(seed=0),
              workers=workers)
    return n / (time.perf_counter() - t)


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    p = load_parameters()
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        run_study(p, n, Path(tmp) / "serial.csv", StudySettings(seed=0), serial=True)
        serial = n / (time.perf_counter() - t)
        one, two = rate(p, n, 1, tmp), rate(p, n, 2, tmp)
    print(f"samples: {n} (cluster start-up included)")
    print(f"serial, no Dask:  {serial:7.1f} samples/s")
    print(f"1 worker:         {one:7.1f} samples/s")
    print(f"2 workers:        {two:7.1f} samples/s")
    print(f"scaling 2/1:      {two / one:7.2f}")


if __name__ == "__main__":
    main()
