"""Guard rails of the time-domain coupling, checked before anything is built or run: the
static wheel load a run may use, the roughness' top frequency and the step (Nyquist, the
stability and accuracy of the scheme's linearised step map, :mod:`railtrack.timedomain.stepmap`).
"""
import numpy as np

from . import stepmap
from ..errors import ParameterError, positive, require
from .excitation import PROFILE_F_TOP, Defect, Harmonics, Profile
from ..statespace.fits import load_fit, model_of
from ..track.hertz import contact_stiffness

__all__ = ["served_load", "top_frequency", "check_step", "SCHEMES"]

SCHEMES = stepmap.SCHEMES


def served_load(params, pad, load=None):
    """The static wheel load of a run, N: ``load``, or the parameter set's when ``None``.

    Checked against the loads the track model serves with ``pad`` (the load fits' range,
    :mod:`railtrack.statespace.loadfits`) before anything is built: :class:`ParameterError` naming
    ``--load`` and the range otherwise.
    """
    if load is None:
        return float(params.load)
    from ..errors import number
    from ..statespace.loadfits import read_load_fits
    F = number("--load", load, "N")
    doc = read_load_fits(params, pad)
    lo, hi = float(doc["load_min"]), float(doc["load_max"])
    if not lo <= F <= hi:
        shown = f"{F:.6g}"
        if lo <= float(shown) <= hi:  # just beyond an end: 6 digits would show the end itself
            shown = repr(F)
        raise ParameterError(f"--load {shown} N is outside the loads served with pad {pad!r}: "
                             f"allowed {lo:.6g} to {hi:.6g} N")
    return F


def _linear_track(params, pad, load):
    """``(model, w0)``: the fitted track linearised at ``load`` (N): today's fixed-load fit
    at the parameter set's load, else the blend of the load-grid fits there."""
    if load == params.load:
        doc = load_fit(params, pad)
        return model_of(doc), doc["static_deflection"]
    from ..statespace.loadfits import LoadFits, read_load_fits
    fits = LoadFits.from_document(read_load_fits(params, pad))
    return fits.model(load), float(fits.static_deflection(load))


def top_frequency(roughness):
    """Highest frequency (Hz) of the roughness content: the top harmonic; for a defect its
    fundamental ``V/L`` (the dip's spectrum falls as f⁻³ beyond); for a measured profile the
    model's top band (``PROFILE_F_TOP``, which the profile must resolve)."""
    if isinstance(roughness, Harmonics):
        return float(np.max(roughness.f))
    if isinstance(roughness, Defect):
        return roughness.speed / roughness.length
    if isinstance(roughness, Profile):  # profiles are required to resolve the model's band
        return PROFILE_F_TOP
    return getattr(roughness, "top_frequency", None)


def _analysis(params, pad, load=None):
    load = params.load if load is None else load
    ss = _linear_track(params, pad, load)[0]
    return ss, params.wheel_mass, float(contact_stiffness(params.contact_constant, load))


def check_step(params, pad, roughness, step, scheme, tolerance=0.01, load=None):
    """Refuse what the coupling cannot do before the run; choose the step when it is ``None``.

    ``load`` (N): the static wheel load the track and the contact are linearised at
    (default: the parameter set's).

    Returns ``(step, info)``: ``info`` holds ``spectral_radius``, ``top_frequency`` (Hz),
    ``predicted_error`` (linearised, at the top frequency) and ``step_chosen``.
    Raises :class:`ParameterError`: roughness above the step's Nyquist frequency, or a step
    whose linearised step map has spectral radius ≥ 1 (the message names the limit).
    """
    require(scheme in SCHEMES, f"--scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    tolerance = positive("--tolerance", tolerance)
    f_top = top_frequency(roughness)
    model = _analysis(params, pad, load)
    chosen = step is None
    if chosen:
        require(f_top is not None, "--step is needed for this roughness (no top frequency)")
        broadband = isinstance(roughness, Profile) or (isinstance(roughness, Harmonics)
                                                         and roughness.f.size > 1)
        f_low = 20.0 if broadband else None  # the tolerance holds on 20 Hz … f_top
        step = stepmap.largest_step(*model, scheme, f_top, tolerance, f_low=f_low)
    h = positive("--step", step, "s")
    if f_top is not None and f_top >= 0.5 / h:
        raise ParameterError(f"the roughness reaches {f_top:.6g} Hz, at or above the Nyquist "
                             f"frequency {0.5 / h:.6g} Hz of --step {h:g} s; use --step < "
                             f"{0.5 / f_top:.3g} s")
    rho = stepmap.spectral_radius(*model, h, scheme)
    if rho >= 1:
        limit = stepmap.stability_limit(*model, scheme, h_max=h)  # h is unstable: below it
        hint = ("" if scheme == "hermite" or stepmap.spectral_radius(*model, h, "hermite") >= 1
                else " (--scheme hermite is stable at this step)")
        raise ParameterError(f"--step {h:g} s is unstable with the {scheme} scheme (spectral "
                             f"radius {rho:.4g} of its linearised step map); it is stable up "
                             f"to {limit:g} s{hint}")
    err = (float(stepmap.step_error(*model, h, scheme, [f_top])[0])
           if f_top is not None and f_top < 0.5 / h else None)
    return h, {"spectral_radius": rho, "top_frequency": f_top, "predicted_error": err,
               "step_chosen": chosen, "tolerance": tolerance}
