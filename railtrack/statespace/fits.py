"""Precomputed state-space fits of the causal track receptance (``models/fits/<pad>.json``).

A fit file carries everything the FMU needs at run time (the model, the static load and
deflection, the fitted band) and the digest of the parameter set it was made from, so
that a stale fit is detected and reported instead of being used.
"""
import json
from pathlib import Path

from ..track.equilibrium import equilibrium_of
from ..errors import ParameterError, StaleFitError
from ..outputs import MARKER, check_file, is_marked_json, write_json
from ..frequency.receptance import rail_receptance
from .siso import StateSpace, fit_receptance
from ..track.parameters import PAD_NAMES

__all__ = ["FIT_BAND", "fits_dir", "make_fit", "fit_document", "is_fit_file",
           "check_fit_outputs", "write_fit", "load_fit", "model_of"]

FIT_BAND = (1.0, 5000.0)  # Hz, weighted ×4 over 6–700 Hz


def fits_dir(params):
    """Folder of the fits of a parameter set: ``fits/`` beside its file."""
    return Path(params.source).parent / "fits"


def make_fit(params, pad):
    """Fit the causal receptance of one pad variant; returns ``(ReceptanceFit, Equilibrium)``."""
    eq = equilibrium_of(params, pad)

    def alpha(f):
        return rail_receptance(params, pad, f, "causal", equilibrium=eq).alpha

    return fit_receptance(alpha, FIT_BAND), eq


def fit_document(params, pad, fit, eq):
    """JSON-ready document of a fit (the ``railtrack fit`` keys and the FMU's data)."""
    poles = fit.model.poles
    doc = {MARKER: "fit", **fit.model.to_dict()}
    doc.update({
        "pad": pad, "order": fit.model.order, "band": list(fit.band),
        "max_rel_error_6_700": fit.max_rel_error_6_700,
        "max_rel_error_band": fit.max_rel_error_band,
        "static_rel_error": fit.static_rel_error,
        "passive": fit.passivity.passive, "passivity_margin": fit.passivity.margin,
        "passivity_enforced": fit.enforced,
        "poles": {"real": poles.real.tolist(), "imag": poles.imag.tolist()},
        "static_load": params.load, "static_deflection": eq.w0,
        "damping": "causal (generalised Maxwell, models/causal.json)",
        "parameter_digest": params.digest, "fit_digest": params.fit_digest,
        "parameter_set": params.name,
        "units": {"input": "N", "output": "m", "A": "1/s"},
    })
    return doc


def is_fit_file(path):
    """True if ``path`` is a fit document railtrack wrote (marker, or the keys of one
    written before the marker)."""
    return is_marked_json(path, "fit", lambda d: {"A", "B", "C", "D", "pad",
                                                  "parameter_digest"} <= set(d))


def check_fit_outputs(params, pads, folder=None, ours=None):
    """The fit files ``fit --write`` will write, checked before any fitting.

    ``folder`` (default :func:`fits_dir`) and ``ours(path)`` (default :func:`is_fit_file`)
    serve the load-grid fits too.
    """
    folder = fits_dir(params) if folder is None else Path(folder)
    if not folder.exists():
        check_file(folder, "fit --write folder")  # its parent must be writable
        return [folder / f"{pad}.json" for pad in pads]
    return [check_file(folder / f"{pad}.json", "fit --write", ours or is_fit_file,
                       "a state-space fit") for pad in pads]


def write_fit(params, pad, doc, folder=None):
    """Write a fit document atomically into ``folder`` (default :func:`fits_dir`); returns
    its path."""
    folder = fits_dir(params) if folder is None else Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{pad}.json"
    write_json(path, doc)
    return path


def load_fit(params, pad, folder=None):
    """Stored fit document of a pad; :class:`StaleFitError` if what it was made from changed.

    ``folder``: where to look (default :func:`fits_dir`; the load-grid fits pass theirs).

    A fit depends on the track's receptance (:data:`railtrack.track.parameters.FIT_INPUTS`) and on the
    causal laws; stale causal laws make it stale too. The returned document carries the
    current ``parameter_digest`` (the set it is valid for; the FMU is labelled with it).
    """
    if pad not in PAD_NAMES:
        raise ParameterError(f"unknown pad {pad!r}; allowed: {', '.join(PAD_NAMES)}")
    path = (fits_dir(params) if folder is None else Path(folder)) / f"{pad}.json"
    return _read_fit(params, path, "'railtrack fit --all --write'")


def _read_fit(params, path, cmd, missing=""):
    """The fit document at ``path``, checked against ``params``; :class:`StaleFitError`
    (missing, unreadable, or made from other values) naming the command ``cmd`` that
    remakes it. ``missing`` is added to the message of a missing file."""
    if not path.exists():
        raise StaleFitError(f"no precomputed fit {path}{missing}; run {cmd}")
    if params.causal_error:
        raise StaleFitError(f"fit {path} is made from the causal laws, which cannot be used: "
                            f"{params.causal_error}, then {cmd}")
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise StaleFitError(f"fit {path} is unreadable ({exc}); run {cmd}") from None
    # fits before the dependency digest carry the digest of the whole parameter set
    current = (doc.get("fit_digest") == params.fit_digest if "fit_digest" in doc
               else doc.get("parameter_digest") == params.digest)
    if not current:
        raise StaleFitError(
            f"fit {path} was made from other track values or causal laws (digest "
            f"{str(doc.get('fit_digest', doc.get('parameter_digest')))[:12]}…, current "
            f"{params.fit_digest[:12]}…); run 'railtrack fit --all --write'")
    return {**doc, "parameter_digest": params.digest}


def model_of(doc):
    """:class:`StateSpace` of a fit document."""
    return StateSpace.from_dict(doc)




# --- several wheels on one rail: MIMO fits of the receptance matrix -------------------------
# ``models/fits/bogie_<layout>.json`` (layout: the wheel positions, m, e.g. ``0_-2.5``),
# made for one pad (the FMU's ports all sit on it; default medium). A MIMO fit takes about
# a minute (order ~50 for two wheels), too slow for build time: it is stored like the
# single-wheel fits and checked for staleness the same way; ``fit --all --write``
# regenerates every bogie fit already in the folder.

BOGIE_PAD = "medium"


def bogie_layout(positions):
    """File-name layout of wheel positions (m): ``0_-2.5`` for wheels at 0 and −2.5 m."""
    return "_".join(f"{float(x):g}" for x in positions)


def bogie_fit_path(params, positions):
    return fits_dir(params) / f"bogie_{bogie_layout(positions)}.json"


def make_bogie_fit(params, positions, pad=BOGIE_PAD):
    """MIMO fit of the causal receptance matrix under wheels at ``positions`` (m), each with
    the static load; returns ``(MatrixFit, BogieEquilibrium)``."""
    from .mimo import fit_receptance_matrix
    from ..frequency.multiwheel import bogie_equilibrium_of, bogie_receptance
    eq = bogie_equilibrium_of(params, pad, positions)

    def alpha(f):
        return bogie_receptance(params, pad, f, eq.positions, "causal", equilibrium=eq).alpha

    return fit_receptance_matrix(alpha, FIT_BAND), eq


def bogie_fit_document(params, pad, fit, eq):
    """JSON-ready document of a MIMO fit: ``A`` (n, n), ``B`` (n, N), ``C`` (N, n), the
    wheel ``positions`` (m) and per-wheel ``static_deflection`` (m)."""
    doc = fit_document(params, pad, fit, eq)
    doc.update({"n_wheels": int(len(eq.positions)),
                "positions": [float(x) for x in eq.positions],
                "static_deflection": [float(w) for w in eq.w0]})
    return doc


def write_bogie_fit(params, doc):
    path = bogie_fit_path(params, doc["positions"])
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, doc)
    return path


def stored_bogie_layouts(params):
    """Wheel positions of the bogie fits stored beside the parameter set."""
    out = []
    for path in sorted(fits_dir(params).glob("bogie_*.json")):
        try:
            out.append(json.loads(path.read_text())["positions"])
        except (OSError, ValueError, KeyError, UnicodeDecodeError):
            continue
    return out


def load_bogie_fit(params, positions):
    """MIMO fit of wheels at ``positions``: the committed one; without one, the fit made on
    demand and cached (:func:`railtrack.statespace.fitcache.cached_bogie_fit`).
    :class:`StaleFitError` if the committed one is
    made from other track values (the rules of :func:`load_fit`)."""
    path = bogie_fit_path(params, positions)
    if not path.exists():
        from .fitcache import cached_bogie_fit
        return cached_bogie_fit(params, positions)
    cmd = ("'railtrack fit --write --positions "
           f"{','.join(f'{float(x):g}' for x in positions)}'")
    return _read_fit(params, path, cmd, f" for wheels at {[float(x) for x in positions]} m")
