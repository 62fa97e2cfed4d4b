"""The README figure of the wheel rolling over the sleepers: the contact force's spectrum on
a smooth rail for the three pads (docs/rolling.md; issue 20 item 3).

Made by ``railtrack figures --rolling --out docs`` (:func:`rolling_figures`): for each
speed and pad the bay FMU (native, FMI 2.0, built from the stored bay fits when missing)
rolls the wheel at ``V`` on a smooth rail through the harness
(:func:`railtrack.timedomain.rolling.simulate_rolling`, hermite scheme); after
:data:`N_SETTLE` bays the contact force over :data:`N_ANALYSE` whole bays gives the
amplitudes of the sleeper-passing lines ``k V/d`` (a periodic signal: its spectrum is
these lines). Same style as :mod:`railtrack.plots` (one journal column, no text below
7 pt).
"""
import math
from pathlib import Path

import numpy as np

from .plots import _caption, _grid, freq_axis, new_figure, pad_style, save, style

__all__ = ["N_SETTLE", "N_ANALYSE", "SPEEDS_KMH", "passing_lines", "rolling_figures"]

N_SETTLE, N_ANALYSE = 10, 20
"""Bays rolled before the analysis window, and bays in it."""
SPEEDS_KMH = (80.0, 160.0)
"""Panels of the figure, km/h."""
F_TOP = 2500.0
"""Highest line shown, Hz (the bay fits' accuracy band)."""


def passing_lines(p, fits, pad, speed, fmu_path, tolerance=0.01):
    """Amplitudes (peak, N) of the contact force's lines ``k V/d`` on a smooth rail, the
    bay FMU ``fmu_path`` (built from ``fits``, :class:`~railtrack.statespace.bayfits.BayFits`)
    rolling at ``speed`` (m/s).

    The step is the one ``simulate`` chooses for ``tolerance``, shortened to a whole number
    of steps per bay so that the window holds whole periods. Returns dict: ``frequency``
    (Hz, the lines up to :data:`F_TOP` and the step's useful band), ``amplitude`` (N),
    ``step`` (s), ``steps_per_bay``.
    """
    from .timedomain.rolling import NoRoughness, RollingTrackFMU, rolling_step, \
        simulate_rolling
    T = fits.bay / speed
    h, info = rolling_step(fits, p, speed, None, "hermite", tolerance, NoRoughness())
    spb = math.ceil(T / h - 1e-9)
    h = T / spb
    track = RollingTrackFMU(fmu_path, pad, speed)
    try:
        run = simulate_rolling(track, p, fits, NoRoughness(), (N_SETTLE + N_ANALYSE) * T,
                               speed, step=h)
    finally:
        track.close()
    i0 = int(round(N_SETTLE * T / h))
    F = np.asarray(run.contact_force[i0:i0 + N_ANALYSE * spb], dtype=float)
    spectrum = 2 * np.abs(np.fft.rfft(F)) / F.size
    f_top = min(F_TOP, float(info["useful_band"]))
    k = np.arange(1, int(f_top * T) + 1)
    return {"frequency": (k / T).tolist(), "amplitude": spectrum[k * N_ANALYSE].tolist(),
            "step": h, "steps_per_bay": spb}


def rolling_figures(p, out, beam="timoshenko", pads=("soft", "medium", "stiff"),
                    speeds_kmh=SPEEDS_KMH, progress=None, fmt="png", dpi=None):
    """Writes ``rolling_smooth.<fmt>`` (the figure) and ``rolling_smooth.json`` (its
    numbers and what they were computed with) into ``out``; returns the paths."""
    from .fmu.bay import ensure_bay_fmu
    from .outputs import marked, write_json
    from .plots_discrete import README_DPI
    from .statespace.bayfiles import bay_fits_of, read_bay_fits
    out = Path(out)
    log = progress or (lambda msg: None)
    path = ensure_bay_fmu(p, beam, "native", log)
    lines = {}
    for kmh in speeds_kmh:
        for pad in pads:
            log(f"smooth rail, {pad} pad, {kmh:g} km/h")
            fits = bay_fits_of(read_bay_fits(p, pad, beam))
            lines[f"{pad} {kmh:g}"] = passing_lines(p, fits, pad, kmh / 3.6, path)
    written = []
    with style():
        fig, axes = new_figure(len(speeds_kmh), 1, height_mm=40 + 35 * len(speeds_kmh),
                               sharex=True)
        axes = np.atleast_1d(axes)
        for ax, kmh in zip(axes, speeds_kmh):
            for pad in pads:
                r = lines[f"{pad} {kmh:g}"]
                ax.plot(r["frequency"], r["amplitude"], label=pad, ms=3, lw=0.8,
                        **pad_style(pad))
            ax.set_yscale("log")
            freq_axis(ax)
            ax.set_ylabel("line amplitude, N")
            V = kmh / 3.6
            ax.set_title(f"{kmh:g} km/h: V/d = {V / p.d:.1f} Hz", fontsize=7)
            _grid(ax)
        axes[0].legend(loc="upper right")
        axes[-1].set_xlabel("frequency (k V/d), Hz")
        _caption(fig, f"Contact force on a smooth rail, wheel rolling over discrete "
                 f"supports ({beam.capitalize()} rail, d = {p.d:g} m, {p.load / 1e3:g} kN, "
                 f"bay FMUs, causal damping): the sleeper-passing lines k V/d")
        written.append(save(fig, out / f"rolling_smooth.{fmt}", dpi or README_DPI))
    doc = {"beam": beam, "bay": p.d, "load": p.load, "speeds_kmh": list(speeds_kmh),
           "settle_bays": N_SETTLE, "analysed_bays": N_ANALYSE, "fmu": str(path),
           "roughness": "none", "parameter_set": p.source, "parameter_digest": p.digest,
           "units": {"frequency": "Hz", "amplitude": "N, peak", "step": "s"},
           "lines": lines}
    jpath = out / "rolling_smooth.json"
    write_json(jpath, marked("rolling-figures", doc))
    written.append(jpath)
    return written
