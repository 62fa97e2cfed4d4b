"""Fits of wheel layouts made on demand (``railtrack.statespace.fitcache``): checked against
the analytical receptance matrix and for passivity here, independently of the checks the
cache records; cached, and rebuilt when the cache entry is damaged, altered or stale.

Measured (two wheels 3 m apart): largest error 7e-4 of the largest entry over 6-700 Hz on
a grid of the test's own (limit 5e-3, the committed fits' limit in test_mimo), the smallest
eigenvalue of ``Y + Y^H`` on 0.1 Hz-100 kHz >= 0.
"""
import json

import numpy as np
import pytest

from railtrack.frequency.multiwheel import bogie_equilibrium_of, bogie_receptance
from railtrack.statespace import fitcache
from railtrack.statespace.fits import load_bogie_fit
from railtrack.statespace.mimo import MatrixStateSpace

X = [0.0, -3.0]  # a layout with no committed fit


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    import railtrack.resources
    folder = tmp_path_factory.mktemp("fits")
    old = railtrack.resources.FIT_CACHE_DIR
    railtrack.resources.FIT_CACHE_DIR = folder
    yield folder
    railtrack.resources.FIT_CACHE_DIR = old


@pytest.fixture(scope="module")
def made(cache, params):
    calls = []
    doc = fitcache.cached_bogie_fit(params, X, progress=calls.append)
    return doc, calls


def test_the_on_demand_fit_meets_the_committed_fits_limits(made, params):
    doc, calls = made
    assert calls and calls[0] == 3 and calls[-1] == 41  # the progress bar was fed
    model = MatrixStateSpace.from_dict(doc)
    assert np.all(np.linalg.eigvals(model.A).real < 0)
    eq = bogie_equilibrium_of(params, "medium", X)
    f = np.geomspace(6.0, 700.0, 777)  # neither the fit's grid nor the recorded check's
    ref = bogie_receptance(params, "medium", f, X, "causal", equilibrium=eq).alpha
    err = np.max(np.abs(model.freqresp(f) - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2)))
    assert err <= 0.005, err
    # passive: Y + Yᴴ (Y = iω α, from the state-space matrices here) has no negative eigenvalue
    w = 2 * np.pi * np.geomspace(0.1, 1e5, 5000)
    eye = np.eye(model.A.shape[0])
    alpha = np.stack([model.C @ np.linalg.solve(1j * x * eye - model.A, model.B) + model.D
                      for x in w])
    Y = 1j * w[:, None, None] * alpha
    assert np.all(np.linalg.eigvalsh(Y + np.conj(np.swapaxes(Y, 1, 2)))[:, 0] >= 0)
    static = model.static_gain
    ref0 = bogie_receptance(params, "medium", [1e-3], X, "causal", equilibrium=eq).alpha[0]
    assert np.abs(static - ref0).max() <= 0.005 * np.abs(ref0).max()
    rec = doc["computed_with"]
    assert rec["fit_digest"] == params.fit_digest and rec["positions_m"] == X
    assert all(doc["checks"]["passed"].values()) and doc["n_wheels"] == 2


def test_a_second_call_reads_the_cache(made, params, monkeypatch):
    def refit(*a, **k):
        raise AssertionError("fitted again")
    monkeypatch.setattr(fitcache, "_make", refit)
    assert fitcache.cached_bogie_fit(params, X)["A"] == made[0]["A"]
    assert load_bogie_fit(params, X)["A"] == made[0]["A"]  # what the FMU build reads


def _stale(doc):
    doc["fit_digest"] = "0" * 64
    doc["content_digest"] = fitcache._content_digest(doc)  # consistent, only stale


def _failed(doc):
    doc["checks"]["passed"]["passive_exact"] = False
    doc["content_digest"] = fitcache._content_digest(doc)


@pytest.mark.parametrize("damage, why", [
    (lambda path, doc: path.write_text(json.dumps(doc)[:1000]), "unreadable"),
    (lambda path, doc: path.write_text(json.dumps({**doc, "A": [[0.0]]})), "digest"),
    (lambda path, doc: (_stale(doc), path.write_text(json.dumps(doc))), "other track values"),
    (lambda path, doc: (_failed(doc), path.write_text(json.dumps(doc))), "checks"),
])
def test_a_bad_cache_entry_is_rebuilt(made, params, monkeypatch, damage, why):
    path = fitcache.cache_path(params, X)
    good = path.read_text()
    made_again = []

    def refit(params_, positions, pad, band, progress):
        made_again.append(positions)
        return json.loads(good)
    monkeypatch.setattr(fitcache, "_make", refit)
    logged = []
    try:
        damage(path, json.loads(good))
        doc = fitcache.cached_bogie_fit(params, X, log=logged.append)
        assert made_again == [X] and doc["A"] == made[0]["A"]
        assert len(logged) == 1 and why in logged[0], logged
        assert path.read_text() == json.dumps(json.loads(good), indent=1) + "\n"  # rewritten
    finally:
        path.write_text(good)


def test_the_committed_fit_is_used_as_before(cache, params):
    before = set(cache.iterdir())
    doc = fitcache.cached_bogie_fit(params, [0.0, -2.5])
    assert "cache_version" not in doc and set(cache.iterdir()) == before
