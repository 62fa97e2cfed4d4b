"""Figure of what the other wheels of a bogie change, per 1/3-octave band (PNG, PDF, SVG)."""
import numpy as np

from .frequency.bogie import level_changes
from .plots import _caption, band_axis, new_figure, save, style
from .frequency.spectra import QUANTITIES

__all__ = ["plot_bogie_levels"]

TITLES = {"contact_force_rms": "a) contact force", "wheel_velocity_rms": "b) wheel velocity",
          "rail_velocity_rms": "c) rail velocity"}


def plot_bogie_levels(params, path, pad="medium", positions=(0.0, -2.5), damping="hysteretic",
                      speed_kmh=None):
    """Band level of each wheel of the bogie minus the single wheel's (dB), one panel per
    quantity, at the exact band centres. Returns the path written."""
    positions = np.asarray(positions, dtype=float)
    centre, dl = level_changes(params, pad, positions, damping, speed_kmh=speed_kmh)
    V = params.speed * 3.6 if speed_kmh is None else speed_kmh
    with style():
        fig, ax = new_figure(3, 1, height_mm=150, sharex=True)
        for a, q in zip(ax, QUANTITIES):
            for j, (x, mk) in enumerate(zip(positions, "os^dv")):
                a.plot(centre, dl[q][j], marker=mk, mfc="none", ms=3,
                       label=f"wheel {j + 1} (x = {x:g} m)")
            a.axhline(0.0, color="k", lw=0.6)
            band_axis(a)
            a.set(ylabel="bogie - single (dB)", title=TITLES[q])
        ax[0].legend(loc="upper left")
        ax[-1].set_xlabel("1/3-octave band (Hz)")
        _caption(fig, f"{positions.size} wheels of {params.load / 1e3:g} kN, spacing "
                      f"{np.ptp(positions):g} m, {pad} pad, {damping} damping, {V:.0f} km/h")
        return save(fig, path)
