"""``compare --support discrete``: a rolling wheel on random roughness, per 1/3-octave band
to 2.5 kHz, with the parametric (sleeper-passing) part shown separately.

Two runs through the same bay FMU with the same step and start: one on the random
roughness, one on a smooth rail (:class:`~railtrack.timedomain.rolling.NoRoughness`). The
smooth run's band rms is the parametric part; the roughness part is the band rms of the
difference of the two runs' time series (the coupled system is close to linear about the
static load, so the difference is the response to the roughness alone, sidebands of the
sleeper passing included). The total is the roughness run's. Band rms over one analysis
window by FFT (:func:`railtrack.timedomain.compare.window_band_rms`; the roughness is
periodic over the window).

Frequency-domain reference: the bay-averaged spectra of the discrete track
(``railtrack.frequency.discrete_spectra.track_model_spectra(..., bay_average=True)``,
docs/model.md section 13) when this build has them; otherwise the reference is absent and
the result says so.
"""
import math

import numpy as np

from ..errors import positive
from ..frequency.roughness import psd_from_spec
from ..frequency.spectra import QUANTITIES, band_levels, band_ratio_db, nominal_band, \
    third_octave_bands
from .compare import window_band_rms
from .excitation import random_roughness
from .rolling import F_TOP, STATIC_LOAD_NOTE, NoRoughness, RollingTrackFMU, rolling_step, \
    simulate_rolling

__all__ = ["compare_rolling", "bay_averaged_reference", "F_LOW"]

F_LOW = 31.5
"""Lowest band of the comparison (nominal, Hz)."""


def bay_averaged_reference(params, pad, beam, speed, psd, f_hi=F_TOP):
    """Bay-averaged band rms ``{quantity: (nb,)}`` of the discrete track (causal damping),
    or ``None`` when this build has no bay-averaged spectra."""
    try:
        from ..frequency.discrete_spectra import track_model_spectra
        from ..frequency.track_models import TrackModel
    except ImportError:
        return None
    s = track_model_spectra(params, pad, TrackModel(support="discrete", beam=beam), "causal",
                            speed_ms=speed, psd=psd, f_lo=F_LOW, f_hi=f_hi, bay_average=True)
    return {q: np.asarray(getattr(s, q), dtype=float) for q in QUANTITIES}


def _series(run, quantity):
    return getattr(run, quantity.removesuffix("_rms"))


def compare_rolling(params, fits, fmu_path, pad="medium", beam="euler-bernoulli", speed=None,
                    window=1.0, settle=0.3, step=None, seed=0, psd=None, scheme="hermite",
                    tolerance=0.01, progress=None, log=None, f_hi=F_TOP, reference=None):
    """Random roughness and a smooth rail on the rolling bay track; returns a JSON-ready
    dict (module docstring).

    ``fits``: the bay fits of ``fmu_path`` (guard rails); ``speed`` m/s (default the
    parameter set's); ``window``, ``settle``, ``step`` s (``step=None``: the largest step
    holding ``tolerance`` to ``f_hi``; the window is rounded to a whole number of bays and the
    step reduced to divide it); ``reference``:
    ``{quantity: band rms}`` to compare with (default :func:`bay_averaged_reference`).
    """
    speed = params.speed if speed is None else positive("--speed", speed, "m/s")
    window, settle = positive("--window", window, "s"), positive("--settle", settle, "s")
    psd = psd_from_spec(params.roughness) if psd is None else psd
    # a whole number of bays: the passing lines fall on the window's FFT bins
    n_bays = max(1, round(window * speed / fits.bay))
    window = n_bays * fits.bay / speed
    rough = random_roughness(psd, speed, window, 20.0, f_hi, seed)
    h, info = rolling_step(fits, params, speed, step, scheme, tolerance, rough, f_top=f_hi)
    chosen = step is None
    h = window / math.ceil(window / h - 1e-6)  # the step divides the window
    h, info = rolling_step(fits, params, speed, h, scheme, tolerance, rough, f_top=f_hi)
    info["step_chosen"] = chosen
    if log:
        log(f"--window {window:.6g} s ({n_bays} bays) and --step {h:.6g} s "
            + (f"chosen (--tolerance {tolerance:g} to {f_hi:g} Hz on the rolling track, "
               f"{scheme} scheme)" if chosen else "(--step reduced to divide the window)"))
    runs = {}
    for name, r in (("roughness", rough), ("smooth", NoRoughness())):
        track = RollingTrackFMU(fmu_path, pad, speed)
        try:
            runs[name] = simulate_rolling(track, params, fits, r, settle + window, speed, h,
                                          scheme, progress, ramp=0.1 * settle,
                                          tolerance=tolerance, guard=False)
        finally:
            track.close()
    centre, lower, upper = third_octave_bands(F_LOW, f_hi)
    k0, n = int(round(settle / h)), int(round(window / h))

    def bands(x):
        return window_band_rms(x[k0:k0 + n], h, lower, upper)
    total = {q: bands(_series(runs["roughness"], q)) for q in QUANTITIES}
    parametric = {q: bands(_series(runs["smooth"], q)) for q in QUANTITIES}
    rough_part = {q: bands(_series(runs["roughness"], q) - _series(runs["smooth"], q))
                  for q in QUANTITIES}
    if reference is None:
        reference = bay_averaged_reference(params, pad, beam, speed, psd, f_hi)

    def listed(d):
        return {q: np.asarray(v).tolist() for q, v in d.items()}
    f_pass = info["passing_frequency"]
    doc = {"support": "discrete", "beam": beam, "pad": pad, "speed": speed,
           "band_centre": centre.tolist(), "band_nominal": nominal_band(centre).tolist(),
           "time_domain": listed(total), "parametric": listed(parametric),
           "roughness_part": listed(rough_part),
           "levels": {k: {q: v.tolist() for q, v in band_levels(d).items()}
                      for k, d in (("time_domain", total), ("parametric", parametric),
                                   ("roughness_part", rough_part))},
           "passing_frequency": f_pass, "static_load_model": STATIC_LOAD_NOTE,
           "passing_harmonics_in_bands": [k * f_pass for k in range(1, int(upper[-1] // f_pass)
                                                                    + 1)],
           "window": window, "window_bays": n_bays, "settle": settle, "step": h,
           "scheme": scheme, "seed": seed,
           "harmonics": int(rough.f.size),
           "wall_time": sum(r.wall_time for r in runs.values()), **info}
    if reference is None:
        doc["frequency_domain_bay_averaged"] = None
        doc["note"] = ("no bay-averaged frequency-domain spectra in this build: the time "
                       "domain is reported alone")
    else:
        doc["frequency_domain_bay_averaged"] = listed(reference)
        doc["difference_db"] = {q: band_ratio_db(total[q], v).tolist()
                                for q, v in reference.items()}
        doc["roughness_part_difference_db"] = {
            q: band_ratio_db(rough_part[q], v).tolist() for q, v in reference.items()}
    return doc
