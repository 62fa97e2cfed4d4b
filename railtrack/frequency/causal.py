"""Calibration of the causal damping law against the paper's hysteretic damping.

Hysteretic damping ``k(1 + iη)`` is not causal: no stable linear system reproduces it,
so the time domain needs a causal law. Per pad variant the generalised Maxwell laws of
both layers (:class:`railtrack.track.damping.Maxwell`, static factor 1, fixed log-spaced
relaxation times, strengths ``exp(a) > 0`` so the law stays passive) are fitted so that
what users look at differs least from the hysteretic model: the largest 1/3-octave
band-level difference of contact force, wheel and rail velocity over 25–630 Hz at the
parameter set's speed. The Kramers–Kronig relations tie a layer's loss factor to the
frequency dependence of its stiffness, which is why a residual difference remains where
the ballast's loss factor of 1 matters most (rail velocity in the lowest bands, contact
force around the wheel-on-track resonance).
"""
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares, minimize

from ..track.damping import Maxwell, fit_maxwell
from ..track.equilibrium import equilibrium_of
from ..errors import ParameterError
from ..outputs import MARKER, check_file, is_marked_json, write_json
from .spectra import QUANTITIES, band_ratio_db, band_spectra

__all__ = ["band_differences", "calibrate_causal", "calibrate_all", "is_causal_file",
           "check_causal_output", "write_causal"]

TAU_BAND = (1.0, 3000.0)  # Hz, span of the relaxation frequencies
CAL_BANDS = (25.0, 630.0)  # Hz, bands whose level differences are minimised


def _laws(x, n):
    """Pad and ballast laws from the log branch strengths (n per layer).

    The static factor is 1: at ω → 0 the causal track has exactly the tangent
    stiffness of the static equilibrium, so a slow force change in the time domain
    deflects the rail as the static solution says.
    """
    tau = tuple(map(float, 1 / (2 * np.pi * np.geomspace(*TAU_BAND, n))))
    e = np.exp(x)
    return (Maxwell(1.0, tuple(map(float, e[:n])), tau),
            Maxwell(1.0, tuple(map(float, e[n:])), tau))


def band_differences(params, pad, f_lo=10.0, f_hi=1000.0):
    """Per band, causal − hysteretic level difference (dB) of the band spectra.

    Returns ``(band_centre, {quantity: dB array})``.
    """
    eq = equilibrium_of(params, pad)
    h = band_spectra(params, pad, "hysteretic", f_lo=f_lo, f_hi=f_hi, equilibrium=eq)
    c = band_spectra(params, pad, "causal", f_lo=f_lo, f_hi=f_hi, equilibrium=eq)
    return h.band_centre, {q: band_ratio_db(getattr(c, q), getattr(h, q)) for q in QUANTITIES}


def calibrate_causal(params, pad, n_branches=5):
    """Causal laws ``(Maxwell pad, Maxwell ballast)`` for one pad variant, and a record.

    Minimises the largest band-level difference (causal − hysteretic, dB) of contact
    force, wheel and rail velocity over the bands 25–630 Hz: least squares first, then
    p-norms of rising order (4, 8, 16) as a smooth approach to the minimax.
    """
    eq = equilibrium_of(params, pad)
    ref = band_spectra(params, pad, "hysteretic", f_lo=CAL_BANDS[0], f_hi=CAL_BANDS[1],
                       equilibrium=eq)

    def diffs(x):
        trial = replace(params, causal={pad: _laws(x, n_branches)})
        band = band_spectra(trial, pad, "causal", f_lo=CAL_BANDS[0], f_hi=CAL_BANDS[1],
                            equilibrium=eq)
        return np.concatenate([band_ratio_db(getattr(band, q), getattr(ref, q))
                               for q in QUANTITIES])

    start = [fit_maxwell(d.eta, 6.0, 700.0, n_branches) for d in
             (params.pad_damping, params.ballast_damping)]
    lo, hi = -10.0, 4.0
    x = np.clip(np.log(np.maximum(np.concatenate([m.g for m in start]), 1e-4)), lo, hi)
    x = least_squares(diffs, x, bounds=(lo, hi)).x
    for p in (4, 8, 16):
        x = minimize(lambda y: np.sum(np.abs(diffs(y)) ** p) ** (1 / p), x,
                     method="L-BFGS-B", bounds=[(lo, hi)] * x.size).x
    laws = _laws(x, n_branches)
    centre, diff = band_differences(replace(params, causal={pad: laws}), pad)
    sel = (centre >= CAL_BANDS[0] * 0.95) & (centre <= CAL_BANDS[1] * 1.05)
    record = {
        "band_centre": centre.tolist(),
        "difference_db": {q: d.tolist() for q, d in diff.items()},
        "max_abs_db_25_630": float(max(np.abs(d[sel]).max() for d in diff.values())),
        "rms_db_25_630": float(np.sqrt(np.mean(np.concatenate([d[sel] for d in diff.values()]) ** 2))),
        "n_branches": n_branches,
    }
    return laws, record


def calibrate_all(params, pads=("soft", "medium", "stiff"), progress=None):
    """:func:`calibrate_causal` for each pad; returns the JSON-ready document."""
    doc = {MARKER: "causal", "parameter_digest": params.base_digest,
           "causal_digest": params.causal_digest,
           "note": "generalised Maxwell laws fitted per pad variant to the hysteretic "
                   "model (railtrack.frequency.causal); difference_db = causal - hysteretic",
           "variants": {}}
    for pad in pads:
        (mp, mb), record = calibrate_causal(params, pad)
        doc["variants"][pad] = {"pad": mp.to_dict(), "ballast": mb.to_dict(), "record": record}
        if progress:
            progress(f"{pad}: max |causal - hysteretic| in 25-630 Hz bands = "
                     f"{record['max_abs_db_25_630']:.2f} dB")
    return doc


def is_causal_file(path):
    """True if ``path`` is a causal-law document railtrack wrote (marker, or the keys of one
    written before the marker)."""
    return is_marked_json(path, "causal",
                          lambda d: {"parameter_digest", "variants"} <= set(d))


def check_causal_output(params):
    """Where ``calibrate-causal --write`` will write, checked before the calibration."""
    if params.causal_path is None:
        raise ParameterError("calibrate-causal --write: the parameter file names no "
                             "damping.causal_file; add e.g. causal_file = \"causal.json\" "
                             "to its [damping] table")
    return check_file(params.causal_path, "damping.causal_file", is_causal_file,
                      "a causal-law file")


def write_causal(path, doc):
    """Write the causal document atomically (temporary file, then rename)."""
    write_json(path, doc)
