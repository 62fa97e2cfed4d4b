"""Step-size study of the coupling: error of the steady-state contact-force amplitude under
1 µm harmonic roughness against the FRF of the fitted model, for both schemes.

The in-process track is used: it equals the FMU to 1e-10 (tests/test_cosim.py).

    python benchmarks/step_study.py
"""
import numpy as np

from railtrack.cosim import InProcessTrack, simulate
from railtrack.excitation import harmonic_roughness
from railtrack.fits import load_fit, model_of
from railtrack.hertz import contact_stiffness
from railtrack.interaction import wheel_rail_frfs
from railtrack.track import load_parameters

FREQS = (100.0, 400.0, 630.0)
STEPS = (1e-4, 5e-5, 2e-5, 1e-5, 5e-6)


def amplitude_error(params, f0, h, scheme):
    run = simulate(InProcessTrack(params, "medium"), params, harmonic_roughness(1e-6, f0),
                   0.25, h, scheme)
    k = run.time[:-1] >= 0.15
    t = run.time[:-1][k] + h / 2
    B = np.column_stack([np.sin(2 * np.pi * f0 * t), np.cos(2 * np.pi * f0 * t),
                         np.ones_like(t), t])
    a, b, *_ = np.linalg.lstsq(B, run.contact_force[:-1][k], rcond=None)[0]
    k_H = float(contact_stiffness(params.contact_constant, params.load))
    ref = wheel_rail_frfs([f0], model_of(load_fit(params, "medium")).freqresp([f0]),
                          params.wheel_mass, k_H, 0.0).contact_force[0]
    return abs(complex(a, b) / 1e-6 / ref - 1)


def main():
    p = load_parameters()
    print("| step (s) | " + " | ".join(f"{s} {f:.0f} Hz" for s in ("explicit", "midpoint")
                                      for f in FREQS) + " |")
    print("|---" * (1 + 2 * len(FREQS)) + "|")
    for h in STEPS:
        cells = [f"{amplitude_error(p, f, h, s) * 100:.4f} %" for s in ("explicit", "midpoint")
                 for f in FREQS]
        print(f"| {h:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
