"""Step-size study of every coupling scheme: error of the steady-state contact-force phasor
(amplitude and phase) under 1 µm harmonic roughness against the FRF of the fitted model, by
simulation, and each scheme's limits from its linearised step map (railtrack.timedomain.stepmap),
checked by simulation at the limit.

The in-process track is used: it equals the FMU to 1e-12 (tests/test_cosim.py). Runs past
a scheme's stability limit are made with the guard off and reported as "diverges".

    python benchmarks/step_study.py
"""
import numpy as np

from railtrack.timedomain import stepmap
from railtrack.timedomain.cosim import InProcessTrack, simulate
from railtrack.timedomain.excitation import harmonic_roughness
from railtrack.statespace.fits import load_fit, model_of
from railtrack.track.hertz import contact_stiffness
from railtrack.frequency.interaction import wheel_rail_frfs
from railtrack.track.parameters import load_parameters

FREQS = (100.0, 400.0, 630.0)
STEPS = (1e-3, 4e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5)


def amplitude_error(params, f0, h, scheme):
    """|H_h/H − 1| of a simulated run, or None when it diverges."""
    run = simulate(InProcessTrack(params, "medium"), params, harmonic_roughness(1e-6, f0),
                   0.25, h, scheme, guard=False)
    if run.meta["contact_lost"] or not np.all(np.isfinite(run.contact_force)):
        return None
    k = run.time[:-1] >= 0.15
    t = run.time[:-1][k] + (0.0 if scheme == "hermite" else h / 2)
    B = np.column_stack([np.sin(2 * np.pi * f0 * t), np.cos(2 * np.pi * f0 * t),
                         np.ones_like(t), t])
    a, b, *_ = np.linalg.lstsq(B, run.contact_force[:-1][k], rcond=None)[0]
    k_H = float(contact_stiffness(params.contact_constant, params.load))
    ref = wheel_rail_frfs([f0], model_of(load_fit(params, "medium")).freqresp([f0]),
                          params.wheel_mass, k_H, 0.0).contact_force[0]
    return abs(complex(a, b) / 1e-6 / ref - 1)


def _cell(e):
    return "diverges" if e is None else f"{e * 100:.2g} %"


def main():
    p = load_parameters()
    model = (model_of(load_fit(p, "medium")), p.wheel_mass,
             float(contact_stiffness(p.contact_constant, p.load)))
    print("| step (s) | " + " | ".join(f"{s} {f:.0f} Hz" for s in stepmap.SCHEMES
                                      for f in FREQS) + " |")
    print("|---" * (1 + len(stepmap.SCHEMES) * len(FREQS)) + "|")
    for h in STEPS:
        cells = [_cell(amplitude_error(p, f, h, s)) for s in stepmap.SCHEMES for f in FREQS]
        print(f"| {h:g} | " + " | ".join(cells) + " |")
    print()
    print("| scheme | largest R10 step, 1 % at 630 Hz | simulated error there | largest R10 "
          "step, 1 % at 155 Hz | stable up to |")
    print("|---|---|---|---|---|")
    for s in stepmap.SCHEMES:
        h630 = stepmap.largest_step(*model, s, 630.0)
        h155 = stepmap.largest_step(*model, s, 155.0)
        limit = stepmap.stability_limit(*model, s)
        print(f"| {s} | {h630:g} s | {_cell(amplitude_error(p, 630.0, h630, s))} | {h155:g} s "
              f"| {'every step to 1e-2 s' if limit is None else f'{limit:g} s'} |")


if __name__ == "__main__":
    main()
