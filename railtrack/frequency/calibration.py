"""Calibration of the reconstructed inputs against the paper's published results.

The paper's pad limit curves, ballast Hertz constant and wheel mass are not in its text.
:func:`calibrate` fits them all at once to the targets of :func:`targets`:

* ballast ``C_H``: medium-pad rigid ballast stiffness ``k2r = 96.681 MN/m²``;
* soft and stiff pad curves (3 parameters each): medium ``k1r = 443.464 MN/m²``,
  static rail displacement under 100 kN (1.465, 1.352, 1.239 mm), elastic-part ratio
  stiff/soft ≈ 2.3 with equal rigid parts, bilinear fit errors below 1.75 %;
* wheel mass: wheel-on-track resonance (peak of ``|H_u|``, hysteretic damping) at 44 Hz.
"""
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, least_squares, minimize_scalar

from ..track.characteristics import HertzBallast, PadCurve, fit_characteristic
from ..track.equilibrium import equilibrium_of
from .interaction import track_frfs
from ..outputs import write_atomic

__all__ = ["PAPER", "Target", "targets", "wheel_on_track_resonance", "calibrate",
           "write_calibration"]

PAPER = {
    "k1r_medium": 443.464e6,  # N/m², rigid part of the medium pad (paper, section 3)
    "k2r_medium": 96.681e6,   # N/m², rigid part of the ballast (paper, section 3)
    "w0": {"soft": 1.465e-3, "medium": 1.352e-3, "stiff": 1.239e-3},  # m, at 100 kN
    "max_rms_error": 0.0191,  # worst bilinear rms error in the paper
    "resonance_hz": 44.0,     # wheel on track (paper, Figure 16)
}


@dataclass(frozen=True)
class Target:
    """One calibration target and what the parameter set reaches."""

    name: str
    target: str
    reached: float
    ok: bool


def wheel_on_track_resonance(params, pad="medium", band=(20.0, 90.0)):
    """Frequency of the peak of ``|H_u|`` (hysteretic damping), Hz."""
    eq = equilibrium_of(params, pad)
    f = np.linspace(*band, 141)

    def neg(fr):
        return -abs(track_frfs(params, pad, np.atleast_1d(fr), equilibrium=eq)
                    .wheel_displacement[0])

    i = int(np.argmin([neg(x) for x in f]))
    lo, hi = f[max(i - 1, 0)], f[min(i + 1, f.size - 1)]
    return float(minimize_scalar(neg, bounds=(lo, hi), method="bounded",
                                 options={"xatol": 1e-4}).x)


def targets(params):
    """Evaluate every calibration target of the issue on a parameter set."""
    out = []
    v = {p: params.variant(p) for p in ("soft", "medium", "stiff")}
    k1r = v["medium"].law.k1r
    out.append(Target("k1r medium (N/m^2)", "443.464e6 within 0.1 %", k1r,
                      abs(k1r / PAPER["k1r_medium"] - 1) <= 1e-3))
    k2r = v["medium"].law.k2r
    out.append(Target("k2r medium (N/m^2)", "96.681e6 within 0.1 %", k2r,
                      abs(k2r / PAPER["k2r_medium"] - 1) <= 1e-3))
    for p in ("soft", "medium", "stiff"):
        w0 = equilibrium_of(params, p).w0
        out.append(Target(f"w0 {p} (m)", f"{PAPER['w0'][p]:.4g} within 0.5 %", w0,
                          abs(w0 / PAPER["w0"][p] - 1) <= 5e-3))
        out.append(Target(f"w0 {p} / w_limit", "< 1", w0 / v[p].w_limit, w0 < v[p].w_limit))
    fits = [v[p].pad_fit for p in v] + [v["medium"].ballast_fit]
    for fit in fits:
        out.append(Target(f"rms error {fit.name}", "<= 1.91 %", fit.rms_error,
                          fit.rms_error <= PAPER["max_rms_error"]))
    for p in v:
        e = v[p].equivalent_rms_error
        out.append(Target(f"rms error equivalent law {p}", "<= 1.91 %", e,
                          e <= PAPER["max_rms_error"]))
    ratio = v["stiff"].law.k1e / v["soft"].law.k1e
    out.append(Target("k1e stiff / k1e soft", ">= 2", ratio, ratio >= 2))
    for p in ("soft", "stiff"):
        dev = v[p].law.k1r / k1r - 1
        out.append(Target(f"k1r {p} / k1r medium - 1", "within +-15 %", dev, abs(dev) <= 0.15))
    f_res = wheel_on_track_resonance(params)
    out.append(Target("wheel-on-track resonance (Hz)", "44 +- 3", f_res, abs(f_res - 44) <= 3))
    return out


def _pads(x):
    """Soft and stiff curves from the scaled unknowns (K_r/1e8, delta/1e-4, Q_c/1e4) × 2."""
    x = [float(v) for v in x]
    return (PadCurve(x[0] * 1e8, x[1] * 1e-4, x[2] * 1e4, "soft"),
            PadCurve(x[3] * 1e8, x[4] * 1e-4, x[5] * 1e4, "stiff"))


def _pad_residuals(x, params):
    soft, stiff = _pads(x)
    trial = replace(params, soft=soft, stiff=stiff)
    v = {p: trial.variant(p) for p in ("soft", "medium", "stiff")}
    res = [(equilibrium_of(trial, p).w0 / PAPER["w0"][p] - 1) * 300 for p in v]
    res.append((v["medium"].law.k1r / PAPER["k1r_medium"] - 1) * 300)
    res.append(v["stiff"].law.k1e / v["soft"].law.k1e - 2.3)
    res.append((v["soft"].law.k1r - v["stiff"].law.k1r) / v["medium"].law.k1r * 20)
    for p in v:  # hinge penalties keep every fit error below 1.75 %
        res.append(max(v[p].pad_fit.rms_error - 0.0175, 0.0) * 1000)
        res.append(max(v[p].equivalent_rms_error - 0.0175, 0.0) * 1000)
    return res


def calibrate(params, progress=None):
    """Calibrated values ``{"C_H", "soft", "stiff", "wheel_mass"}`` starting from ``params``."""
    say = progress or (lambda msg: None)
    kbr = PAPER["k2r_medium"] * params.d

    def k_rigid(C):
        return fit_characteristic(HertzBallast(C), params.q_max, params.n_samples).law.k_rigid

    C_H = brentq(lambda C: k_rigid(C) - kbr, 0.2 * params.ballast.C_H,
                 5 * params.ballast.C_H, xtol=1e-3)
    say(f"ballast C_H = {C_H:.6e} N/m^1.5")
    params = replace(params, ballast=HertzBallast(C_H))
    s, t = params.soft, params.stiff
    x0 = [s.K_r / 1e8, s.delta / 1e-4, s.Q_c / 1e4, t.K_r / 1e8, t.delta / 1e-4, t.Q_c / 1e4]
    sol = least_squares(_pad_residuals, x0, args=(params,), x_scale=0.5,
                        bounds=([0.5, 0.1, 0.1] * 2, [10, 20, 10] * 2))
    soft, stiff = _pads(sol.x)
    say(f"pads: soft {soft}, stiff {stiff}")
    params = replace(params, soft=soft, stiff=stiff)
    target = PAPER["resonance_hz"]
    mass = brentq(lambda M: wheel_on_track_resonance(replace(params, wheel_mass=M)) - target,
                  0.5 * params.wheel_mass, 2 * params.wheel_mass, xtol=0.01)
    say(f"wheel mass = {mass:.2f} kg")
    return {"C_H": float(C_H), "soft": soft, "stiff": stiff, "wheel_mass": float(mass)}


def write_calibration(path, values):
    """Write calibrated values into a parameter file in place (other lines untouched).

    The new text is written to a temporary file first and moved over the original, so
    a failure leaves the file as it was.
    """
    path = Path(path)
    text = path.read_text()
    edits = {("ballast", "C_H"): values["C_H"], ("wheel", "mass"): values["wheel_mass"]}
    for name in ("soft", "stiff"):
        c = values[name]
        edits.update({(f"pad.{name}", "K_r"): c.K_r, (f"pad.{name}", "delta"): c.delta,
                      (f"pad.{name}", "Q_c"): c.Q_c})
    section, lines = None, []
    for line in text.splitlines(keepends=True):
        m = re.match(r"\s*\[([^\]]+)\]", line)
        if m:
            section = m.group(1).strip()
        m = re.match(r"(\s*)([A-Za-z_]+)(\s*=\s*)([^#\n]*?)(\s*(#.*)?)$", line.rstrip("\n"))
        if m and (section, m.group(2)) in edits:
            line = (f"{m.group(1)}{m.group(2)}{m.group(3)}{float(edits[(section, m.group(2))])!r}"
                    f"{m.group(5)}\n")
        lines.append(line)
    write_atomic(path, lambda t: t.write_text("".join(lines)))
