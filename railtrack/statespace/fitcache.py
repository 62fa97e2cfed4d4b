"""MIMO fits of any wheel layout, made on demand and cached in the user's cache folder.

A layout without a committed fit (``models/fits/bogie_<layout>.json``, which stay as they
are) is fitted when first asked for and stored in :data:`railtrack.resources.FIT_CACHE_DIR`
(``fmu_build/fits/`` in a source tree, ``~/.cache/railtrack/fits/`` otherwise), named by the
layout and the digest of what the fit depends on (:attr:`TrackParameters.fit_digest`).

The fit is :func:`railtrack.statespace.mimo.fit_receptance_matrix` (fast vector fitting)
and is checked before it is stored, as the committed fits are checked (tests/test_mimo.py):
stable poles, within :data:`MAX_REL_ERROR` of the largest entry over 6-700 Hz and at the
static point, on the fit's own grid and against the analytical receptance matrix on an
independent grid, and passive (the exact test, and the smallest eigenvalue of
``Y + Y^H`` on a dense grid). A fit that fails is not stored (:class:`ConvergenceError`).
The document records what it was computed with (``computed_with``) and the checks
(``checks``), and carries the digest of its own content: a cached entry that is unreadable,
altered, for other track values or another layout, or from another version of this code is
rebuilt, never used.
"""
import contextlib
import ctypes
import hashlib
import json
import platform

from pathlib import Path

import numpy as np

from ..errors import ConvergenceError, StaleFitError
from ..outputs import MARKER, write_json

__all__ = ["CACHE_VERSION", "MAX_REL_ERROR", "cache_path", "cached_bogie_fit", "check_fit"]

CACHE_VERSION = 1
"""Version of the cached document and of the way it is made; another version is rebuilt."""
MAX_REL_ERROR = 0.005
"""Largest error of a cached fit, relative to the largest entry (6-700 Hz, static)."""


_READ = {}  # the entry read and found usable, by path, modification time and size


def cache_path(params, positions):
    """Path of the cached fit of wheels at ``positions`` (m) for ``params``."""
    from ..resources import FIT_CACHE_DIR
    from .fits import bogie_layout
    return FIT_CACHE_DIR / f"bogie_{bogie_layout(positions)}_{params.fit_digest[:16]}.json"


def _content_digest(doc):
    body = {k: v for k, v in doc.items() if k != "content_digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _usable(doc, params, positions):
    """Why the cached ``doc`` cannot be used, or ``None`` when it can."""
    if not isinstance(doc, dict) or doc.get(MARKER) != "fit":
        return "not a fit document"
    if doc.get("content_digest") != _content_digest(doc):
        return "its content does not match its digest (altered or damaged)"
    if doc.get("cache_version") != CACHE_VERSION:
        return f"made by cache version {doc.get('cache_version')}, not {CACHE_VERSION}"
    if doc.get("fit_digest") != params.fit_digest:
        return "made from other track values or causal laws"
    if not np.allclose(doc.get("positions", []), positions, rtol=0, atol=1e-9):
        return "made for other wheel positions"
    if not all(doc.get("checks", {}).get("passed", {}).values()) or \
            not doc.get("checks", {}).get("passed"):
        return "its checks did not pass"
    return None


def check_fit(params, fit, eq, pad):
    """The checks of a bogie fit (module docstring); returns the ``checks`` record, whose
    ``passed`` entries say which held."""
    from ..frequency.multiwheel import bogie_receptance
    from .mimo import hermitian_part_min, matrix_passivity
    model = fit.model
    f = np.linspace(6.0, 700.0, 1500)  # not the fit's log grid
    ref = bogie_receptance(params, pad, f, eq.positions, "causal", equilibrium=eq).alpha
    err = float(np.max(np.abs(model.freqresp(f) - ref).max(axis=(1, 2))
                       / np.abs(ref).max(axis=(1, 2))))
    exact = matrix_passivity(model)
    dense = float(np.min(hermitian_part_min(model, 2 * np.pi * np.geomspace(0.1, 1e5, 4000))))
    passed = {"stable": bool(np.all(model.poles.real < 0)),
              "max_rel_error_6_700": fit.max_rel_error_6_700 <= MAX_REL_ERROR,
              "static_rel_error": fit.static_rel_error <= MAX_REL_ERROR,
              "independent_grid": err <= MAX_REL_ERROR,
              "passive_exact": bool(exact.passive), "passive_dense_grid": dense >= 0}
    return {"independent_grid_6_700_max_rel_error": err,
            "independent_grid": "1500 points linear 6-700 Hz against bogie_receptance (causal)",
            "passivity_exact": bool(exact.passive),
            "min_eig_Y_plus_YH_dense": dense,
            "dense_grid": "4000 points log 0.1 Hz-100 kHz",
            "limit": MAX_REL_ERROR, "passed": passed}


def cached_bogie_fit(params, positions, progress=None, log=None):
    """The bogie fit document of wheels at ``positions`` (m): the committed one when there
    is one (a stale committed fit raises :class:`StaleFitError`, as before), else the
    cached one, made (and checked, and stored) when missing or unusable.

    ``progress(n_pairs)``: called while fitting (each number of pole pairs tried, 3 ... 40;
    then 41 for the checks); ``log(message)``: told why a cache entry is rebuilt.
    """
    from .fits import BOGIE_PAD, FIT_BAND, bogie_fit_document, bogie_fit_path, load_bogie_fit
    positions = [float(x) for x in positions]
    if bogie_fit_path(params, positions).exists():
        return load_bogie_fit(params, positions)
    if params.causal_error:
        raise StaleFitError(f"a fit for wheels at {positions} m needs the causal laws, which "
                            f"cannot be used: {params.causal_error}")
    path = cache_path(params, positions)
    if path.exists():
        try:
            stat = path.stat()
            key = (str(path), stat.st_mtime_ns, stat.st_size, params.fit_digest)
            doc = _READ.get(key)
            if doc is None:
                doc = json.loads(path.read_text())
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            doc, why = None, f"unreadable ({exc})"
        else:
            why = _usable(doc, params, positions) if key not in _READ else None
        if why is None:
            _READ.clear()  # one entry: the layout of the run
            _READ[key] = doc
            return {**doc, "parameter_digest": params.digest}
        if log:
            log(f"rebuilding the cached fit {path}: {why}")
    doc = _make(params, positions, BOGIE_PAD, FIT_BAND, progress)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, doc)
    except OSError as exc:  # an unwritable cache: used for this run only
        if log:
            log(f"the fit could not be cached in {path} ({exc.strerror}); it is used for "
                "this run only")
    return {**doc, "parameter_digest": params.digest}


@contextlib.contextmanager
def one_blas_thread():
    """OpenBLAS (numpy's and scipy's bundled copies) with one thread inside the block, its
    thread count restored after. The fit's many small QR factorisations (about 1000 x 100)
    pay more for threads than they gain, far more on a machine whose cores are busy
    (measured: a four-wheel fit 83 s per pole count with the default threads on two shared
    cores, 1.6 s with one). Nothing changes where the library or its functions are not
    found."""
    import scipy
    restore = []
    names = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
             ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
             ("openblas_get_num_threads", "openblas_set_num_threads"))
    for mod in (np, scipy):
        folder = Path(mod.__file__).parent.with_name(Path(mod.__file__).parent.name + ".libs")
        for path in sorted(folder.glob("*openblas*")) if folder.is_dir() else ():
            try:
                lib = ctypes.CDLL(str(path))  # loaded already: the same library
            except OSError:
                continue
            for get, put in names:
                if hasattr(lib, get) and hasattr(lib, put):
                    getattr(lib, put).argtypes = [ctypes.c_int]
                    restore.append((getattr(lib, put), int(getattr(lib, get)())))
                    getattr(lib, put)(1)
                    break
    try:
        yield
    finally:
        for put, n in restore:
            put(n)


def _make(params, positions, pad, band, progress):
    import scipy

    from .. import __version__
    from ..frequency.multiwheel import bogie_equilibrium_of, bogie_receptance
    from .fits import bogie_fit_document
    from .mimo import fit_receptance_matrix
    eq = bogie_equilibrium_of(params, pad, positions)

    def alpha(f):
        return bogie_receptance(params, pad, f, eq.positions, "causal", equilibrium=eq).alpha

    with one_blas_thread():
        fit = fit_receptance_matrix(alpha, band, fast=True, progress=progress)
        if progress is not None:
            progress(41)
        checks = check_fit(params, fit, eq, pad)
    if not all(checks["passed"].values()):
        failed = ", ".join(k for k, v in checks["passed"].items() if not v)
        raise ConvergenceError(f"the fit for wheels at {positions} m failed its checks "
                               f"({failed}; errors {fit.max_rel_error_6_700:.2g} on the fit "
                               f"grid, {checks['independent_grid_6_700_max_rel_error']:.2g} on "
                               f"an independent grid, limit {MAX_REL_ERROR}); it is not stored")
    doc = bogie_fit_document(params, pad, fit, eq)
    doc.update({
        "cache_version": CACHE_VERSION, "checks": checks,
        "computed_with": {
            "railtrack": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "python": platform.python_version(),
            "method": "railtrack.statespace.mimo.fit_receptance_matrix (common-pole vector "
                      "fitting, fast relaxed QR step; passivity enforced where needed)",
            "band_hz": list(band), "pad": pad, "positions_m": positions,
            "parameter_set": str(params.source), "fit_digest": params.fit_digest}})
    doc["content_digest"] = _content_digest(doc)
    return doc
