"""Load-grid fits: accuracy at dense loads against the analytical receptance and the
equilibrium, exact passivity of every blend, the static curve, staleness, size."""
import json
import shutil
import zlib
from pathlib import Path

import numpy as np
import pytest

from railtrack.cli import main
from railtrack.track.equilibrium import equilibrium_of, solve_equilibrium
from railtrack.errors import ParameterError, StaleFitError
from railtrack.statespace.fits import load_fit, model_of
from railtrack.statespace.loadfits import (LOAD_MIN, LoadFits, _grid_point, blend_weights, dense_loads,
                                load_fits_dir, make_load_fits, read_load_fits,
                                transition_loads, write_load_fits)
from railtrack.frequency.receptance import rail_receptance
from railtrack.statespace.siso import passivity
from railtrack.track.parameters import load_parameters

PADS = ("soft", "medium", "stiff")
F_CHECK = np.arange(6.0, 700.5, 1.0)  # 1 Hz steps: not the grid the fits were checked on


@pytest.fixture(scope="module")
def docs(params):
    return {pad: read_load_fits(params, pad) for pad in PADS}


@pytest.fixture(scope="module")
def fits(docs):
    return {pad: LoadFits.from_document(d) for pad, d in docs.items()}


@pytest.mark.parametrize("pad", PADS)
def test_range_is_the_lightest_load_to_the_applicability_limit(params, docs, pad):
    doc = docs[pad]
    assert doc["load_min"] == LOAD_MIN == doc["grid"][0]["load"]
    hi = doc["load_max"]
    assert doc["grid"][-1]["load"] == hi
    assert equilibrium_of(params, pad, hi).w0 <= params.variant(pad).w_limit
    with pytest.raises(ParameterError, match="applicability limit"):
        equilibrium_of(params, pad, hi + 100.0)  # the limit is floored to 100 N
    loads = [g["load"] for g in doc["grid"]]
    assert params.load in loads and all(t in loads for t in doc["transition_loads"])


@pytest.mark.parametrize("pad", PADS)
def test_transition_loads_are_where_zones_appear(params, pad):
    f1, f2 = transition_loads(params, pad)
    counts = [equilibrium_of(params, pad, f).n_active
              for f in (f1 * (1 - 1e-6), f1 * (1 + 1e-6), f2 * (1 - 1e-6), f2 * (1 + 1e-6))]
    assert counts == [1, 2, 2, 3], counts


@pytest.mark.parametrize("pad", PADS)
def test_blend_at_dense_loads_matches_receptance_and_equilibrium(params, docs, fits, pad):
    """200 uniform loads plus 15 just above each transition load (0.01 N to 3 kN)."""
    fl = fits[pad]
    loads = dense_loads(fl, n=200, per_transition=15, transitions=docs[pad]["transition_loads"])
    grid = set(fl.loads)
    assert len(loads) >= 220 and sum(F in grid for F in loads) <= 2  # between grid points
    err, stat, margin = [], [], []
    v = params.variant(pad)  # equilibrium_of, without rebuilding the variant per load
    for F in loads:
        m = fl.model(F)
        eq = solve_equilibrium(v.law, params.EI, F, w_limit=v.w_limit)
        alpha = rail_receptance(params, pad, F_CHECK, "causal", equilibrium=eq).alpha
        err.append(np.max(np.abs(m.freqresp(F_CHECK) / alpha - 1)))
        stat.append(abs(fl.static_deflection(F) / eq.w0 - 1))
        assert np.all(m.poles.real < 0), F
        chk = passivity(m)
        assert chk.passive, (F, chk.violations)
        margin.append(chk.margin)
    err, stat = np.array(err), np.array(stat)
    worst = loads[np.argmax(err)]
    assert err.max() <= 0.005, f"max rel error {err.max():.3%} at {worst:.1f} N"
    assert stat.max() <= 2.5e-5, f"static deflection off by {stat.max():.2e}"
    assert min(margin) > 0.01, f"passivity margin {min(margin):.4f}"


@pytest.mark.parametrize("pad", PADS)
def test_blends_are_passive_on_a_dense_frequency_grid_too(params, docs, fits, pad):
    """Second method to the exact pencil test: Re Y(iω) >= 0 sampled at 100 000 points."""
    fl = fits[pad]
    w = 2 * np.pi * np.geomspace(1e-3, 1e5, 100_000)
    for F in [t + d for t in docs[pad]["transition_loads"] for d in (0.3, 30.0)] + [77.7e3]:
        m = fl.model(F)
        Y = 1j * w * m(1j * w)
        assert np.all(Y.real >= -1e-12 * np.abs(Y).max()), F


def test_positive_blend_is_linear_in_the_mobility(fits):
    """The passivity argument: Re Y of the blend is the weighted sum of the parts'."""
    fl = fits["soft"]
    j = int(np.argmax(np.diff(fl.loads) > 0))
    a, b = fl.models[j + 1], fl.models[j + 2]
    w = 2 * np.pi * np.geomspace(1, 5000, 500)
    lo, hi = fl.loads[j + 1], fl.loads[j + 2]
    for F in np.linspace(lo, hi, 7)[1:-1]:
        jj, lam = fl.weights(F)
        assert jj == j + 1 and 0 < lam < 1
        ref = -w * ((1 - lam) * a(1j * w) + lam * b(1j * w)).imag
        got = -w * fl.model(F)(1j * w).imag
        assert np.allclose(got, ref, rtol=1e-9, atol=0)
        assert passivity(fl.model(F)).passive


@pytest.mark.parametrize("pad", PADS)
def test_static_compliance_is_the_slope_of_the_static_curve(params, docs, pad):
    """α(ω → 0) of the linearised track = dw0/dF of the nonlinear equilibrium (central
    differences), and each grid fit's static gain meets it."""
    trans = docs[pad]["transition_loads"]
    for g in docs[pad]["grid"][::5]:
        F = g["load"]
        if min(abs(F - t) for t in trans) < 20.0 or F + 1 > docs[pad]["load_max"]:
            continue
        d = (equilibrium_of(params, pad, F + 1.0).w0
             - equilibrium_of(params, pad, F - 1.0).w0) / 2.0
        assert g["static_compliance"] == pytest.approx(d, rel=4e-6, abs=0), F
        assert model_of(g).static_gain == pytest.approx(d, rel=1.5e-3, abs=0), F


@pytest.mark.parametrize("pad", PADS)
def test_static_curve_is_monotone(fits, pad):
    """Fritsch–Carlson: slopes > 0 and (m_k/Δ)² + (m_k+1/Δ)² <= 9 on every interval."""
    fl = fits[pad]
    delta = np.diff(fl.w0) / np.diff(fl.loads)
    assert np.all(fl.compliance > 0) and np.all(delta > 0)
    r = (fl.compliance[:-1] / delta) ** 2 + (fl.compliance[1:] / delta) ** 2
    assert r.max() <= 9, r.max()
    F = np.linspace(*fl.load_range, 20001)
    assert np.all(np.diff(fl.static_deflection(F)) > 0)
    # the scalar fast paths (stepping loop) and the vectorised ones agree
    some = F[::997]
    assert np.allclose(fl.static_deflection(some),
                       [fl.static_deflection(float(f)) for f in some], rtol=1e-14, atol=0)
    j, lam = blend_weights(fl.loads, fl.origins, some)
    assert np.array_equal(j, [fl.weights(float(f))[0] for f in some])
    assert np.allclose(lam, [fl.weights(float(f))[1] for f in some], rtol=1e-13, atol=0)


@pytest.mark.parametrize("pad", PADS)
def test_at_the_parameter_sets_load_the_blend_is_todays_fit(params, fits, pad):
    m, today = fits[pad].model(params.load), model_of(load_fit(params, pad))
    assert np.array_equal(m.A, today.A) and np.array_equal(m.C, today.C)
    assert fits[pad].static_deflection(params.load) == load_fit(params, pad)["static_deflection"]


def test_a_stored_grid_fit_equals_a_fresh_one(params, docs):
    g = docs["medium"]["grid"][7]
    fresh = _grid_point(params, "medium", g["load"])
    f = np.geomspace(1, 5000, 400)
    assert np.allclose(model_of(fresh).freqresp(f), model_of(g).freqresp(f), rtol=1e-6, atol=0)
    assert fresh["static_deflection"] == pytest.approx(g["static_deflection"], rel=1e-12, abs=0)


def test_load_outside_the_range_is_an_error(fits):
    with pytest.raises(ParameterError, match=r"static load 10000 N is outside .* allowed "
                                             r"20000 to 1\d+ N"):
        fits["medium"].model(10e3)
    with pytest.raises(ParameterError, match="static load must be finite"):
        fits["medium"].model(float("nan"))


def test_stale_or_missing_load_fits_are_an_error(changed_params):
    models, changed = changed_params
    with pytest.raises(StaleFitError, match="fit --all --write"):
        read_load_fits(changed, "medium")
    (models / "load_fits" / "soft.json").unlink()
    with pytest.raises(StaleFitError, match="no precomputed fit .*soft.json"):
        read_load_fits(changed, "soft")


def test_fmu_data_stays_small(params):
    """All three pads' grids within the FMU budget (2 MB), measured sizes in the message:
    the models as C doubles with full A matrices (n² + 2n + 4 per grid load), the JSON."""
    raw = [(load_fits_dir(params) / f"{p}.json").read_bytes() for p in PADS]
    doubles = sum((g["order"] ** 2 + 2 * g["order"] + 4)
                  for b in raw for g in json.loads(b)["grid"])
    packed = sum(len(zlib.compress(b, 9)) for b in raw)
    text = sum(len(b) for b in raw)
    assert doubles * 8 < 500e3 and packed < 500e3 and text < 1.5e6, (doubles * 8, packed, text)


def test_fit_cli_reports_the_load_fits(capsys, docs):
    assert main(["fit", "--all", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for pad in PADS:
        assert {"A", "order", "max_rel_error_6_700", "passive"} <= set(out[pad])
        lf = out[pad]["load_fits"]
        assert lf["grid_loads"] == len(docs[pad]["grid"]) and lf["dense_all_passive"]
        assert lf["dense_max_rel_error_6_700"] <= 0.005


def test_make_write_and_read_a_coarse_grid(tmp_path, params):
    """The refinement path of 'fit --all --write' with a loose 3 % target: every interval
    meets it at its midpoint, the document round-trips and is fresh for its parameters."""
    models = tmp_path / "models"
    shutil.copytree(Path(params.source).parent, models)
    changed = load_parameters(models / "uic60_cfr.toml")
    tol = 0.03
    doc = make_load_fits(changed, "stiff", tol=tol, check_loads=[25e3, 90e3])
    loads = [g["load"] for g in doc["grid"]]
    assert loads[0] == LOAD_MIN and changed.load in loads and len(loads) < 30
    fl = LoadFits.from_document(doc)
    v = changed.variant("stiff")
    for a, b in zip(loads[:-1], loads[1:]):
        F = (a + b) / 2
        eq = solve_equilibrium(v.law, changed.EI, F, w_limit=v.w_limit)
        ref = rail_receptance(changed, "stiff", F_CHECK, "causal", equilibrium=eq).alpha
        err = np.max(np.abs(fl.model(F).freqresp(F_CHECK) / ref - 1))
        assert err <= 1.5 * tol, (F, err)
    path = write_load_fits(changed, "stiff", doc)
    assert path == models / "load_fits" / "stiff.json"
    assert read_load_fits(changed, "stiff")["grid"] == json.loads(json.dumps(doc))["grid"]
    assert doc["dense_check"]["n_loads"] == 2 and doc["dense_check"]["all_passive"]


def test_foreign_load_fits_file_is_refused_before_any_fit(tmp_path, params, capsys,
                                                          monkeypatch):
    import railtrack.statespace.fits
    import railtrack.statespace.loadfits

    def ran(*a, **k):
        raise AssertionError("fitting started before the refusal")
    monkeypatch.setattr(railtrack.statespace.fits, "make_fit", ran)
    monkeypatch.setattr(railtrack.statespace.loadfits, "make_load_fits", ran)
    models = tmp_path / "models"
    shutil.copytree(Path(params.source).parent, models)
    (models / "load_fits" / "soft.json").write_text('{"my": "notes"}\n')
    code = main(["fit", "--all", "--write", "--params", str(models / "uic60_cfr.toml")])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.startswith("railtrack: error: ") and len(err.strip().splitlines()) == 1
    assert "load_fits/soft.json exists and is not a state-space fit" in err, err
    assert (models / "load_fits" / "soft.json").read_text() == '{"my": "notes"}\n'
