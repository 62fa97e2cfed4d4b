"""The pad-variability study: determinism, Dask equals serial, resume, limits, bad input."""
import json

import numpy as np
import pytest

from railtrack.characteristics import MixedPad
from railtrack.cli import main
from railtrack.errors import ParameterError
from railtrack.spectra import band_spectra
from railtrack.study import (QUANTITIES, StudySettings, columns, draw, evaluate, load_results,
                             results_digest, run_study, summarise)


def test_sample_depends_only_on_seed_and_index():
    s = StudySettings(seed=7, width=0.5)
    assert draw(s, 12) == draw(StudySettings(seed=7, width=0.5), 12)
    assert draw(s, 12) != draw(s, 13) and draw(s, 12) != draw(StudySettings(seed=8, width=0.5), 12)
    t = np.array([draw(s, i) for i in range(500)])
    assert t.min() >= 0.25 and t.max() <= 0.75  # half the band, centred on the medium pad


def test_band_pads_are_monotone_and_between_the_limits(params):
    Q = np.linspace(0, 80e3, 2001)
    for t_lo, t_hi in ((0, 1), (1, 0), (0.2, 0.9), (0.5, 0.5)):
        pad = MixedPad(params.soft, params.stiff, t_lo, t_high=t_hi)
        u = pad.deflection(Q)
        assert np.all(np.diff(u) > 0)
        assert np.all(u <= params.soft.deflection(Q) + 1e-15)
        assert np.all(u >= params.stiff.deflection(Q) - 1e-15)
        assert np.allclose(pad.load(u), Q, rtol=1e-9, atol=1e-6)
        # compliance is the derivative of the deflection
        du = np.gradient(u, Q)
        assert np.allclose(pad.compliance(Q)[5:-5], du[5:-5], rtol=1e-4)


@pytest.mark.parametrize("name,t", [("soft", 0.0), ("medium", 0.5), ("stiff", 1.0)])
def test_limits_reproduce_the_single_variant_results(params, name, t):
    row = dict(zip(columns(), _row_at(params, t)))
    ref = band_spectra(params, name)
    for q in QUANTITIES:
        got = np.array([row[c] for c in columns() if c.startswith(q)])
        assert np.allclose(got, getattr(ref, q), rtol=1e-9)
    # the same curve through another floating-point path (MixedPad at t = 0 or 1)
    assert row["k_rigid"] == pytest.approx(params.variant(name).law.pad.k_rigid, rel=1e-8)


def _row_at(params, t):
    """A study row for a pad fixed at band position t (both ends)."""
    from railtrack import study
    s = StudySettings(seed=0, width=1.0)
    orig = study.draw
    study.draw = lambda settings, i: (t, t)
    try:
        return evaluate(params, s, 0)
    finally:
        study.draw = orig


def test_dask_cluster_equals_serial_and_resume(params, tmp_path):
    s = StudySettings(seed=3, width=0.8)
    serial, c1, r1 = run_study(params, 12, tmp_path / "serial.csv", s, serial=True)
    dask, c2, r2 = run_study(params, 12, tmp_path / "dask.csv", s, workers=2)
    assert (c1, r1, c2, r2) == (12, 0, 12, 0)
    assert results_digest(serial, 12) == results_digest(dask, 12)
    # interrupt: keep 5 finished rows and half of a sixth, then resume
    path = tmp_path / "serial.csv"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:6]) + lines[6][:40])
    assert len(load_results(path)) == 5
    resumed, computed, reused = run_study(params, 12, path, s, serial=True)
    assert (computed, reused) == (7, 5)
    assert results_digest(resumed, 12) == results_digest(serial, 12)
    # extending the study reuses every earlier sample
    more, computed, reused = run_study(params, 15, path, s, serial=True)
    assert (computed, reused) == (3, 12)
    assert results_digest(more, 12) == results_digest(serial, 12)


def test_summary_percentiles_and_sensitivity(params, tmp_path):
    rows, *_ = run_study(params, 30, tmp_path / "s.csv", StudySettings(seed=1), serial=True)
    sm = summarise(rows)
    for q in QUANTITIES:
        assert np.all(sm[f"{q}_p5"] <= sm[f"{q}_p50"]) and np.all(sm[f"{q}_p50"] <= sm[f"{q}_p95"])
        assert np.all(sm[f"{q}_spread_db"] >= 0)
    # the sensitivity predicts a sample's level from the medium one (first order)
    data = np.array([rows[i] for i in sorted(rows)])
    cols = columns()
    j = cols.index("contact_force_rms_158.5")
    level = 20 * np.log10(data[:, j])
    X = np.log(data[:, [cols.index("k_elastic"), cols.index("k_rigid")]] / data[:, [
        cols.index("k_elastic"), cols.index("k_rigid")]].mean(0))
    b = np.array([sm["contact_force_rms_sens_elastic_db"][list(np.round(sm["band_centre"], 1))
                                                           .index(158.5)],
                  sm["contact_force_rms_sens_rigid_db"][list(np.round(sm["band_centre"], 1))
                                                        .index(158.5)]]) / np.log(1.1)
    pred = level.mean() + X @ b - (X @ b).mean()
    assert np.corrcoef(pred, level)[0, 1] > 0.8


def test_settings_mismatch_and_bad_input(params, tmp_path):
    path = tmp_path / "a.csv"
    run_study(params, 2, path, StudySettings(seed=1), serial=True)
    with pytest.raises(ParameterError, match="other settings"):
        run_study(params, 2, path, StudySettings(seed=2), serial=True)
    with pytest.raises(ParameterError, match="--width"):
        StudySettings(width=0.0)
    with pytest.raises(ParameterError, match="--width"):
        StudySettings(width=1.5)
    with pytest.raises(ParameterError, match="--samples"):
        run_study(params, 0, tmp_path / "b.csv", StudySettings(), serial=True)


@pytest.mark.parametrize("argv,needle", [
    (["--samples", "0"], "--samples"),
    (["--samples", "-3"], "--samples"),
    (["--samples", "2", "--width", "0"], "--width"),
    (["--samples", "2", "--width", "1.2"], "--width"),
    (["--samples", "2", "--scheduler", "tcp://127.0.0.1:9"], "cannot reach"),
])
def test_study_cli_errors(tmp_path, capsys, argv, needle):
    code = main(["study", "--out", str(tmp_path / "x.csv"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_study_cli_json(tmp_path, capsys):
    out = tmp_path / "study.csv"
    assert main(["study", "--samples", "6", "--serial", "--seed", "4", "--out", str(out),
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) >= {"samples", "computed", "reused", "results_digest", "out"}
    assert (doc["samples"], doc["computed"], doc["reused"]) == (6, 6, 0)
    assert main(["study", "--samples", "6", "--workers", "2", "--seed", "4", "--out", str(out),
                 "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["reused"] == 6 and again["results_digest"] == doc["results_digest"]
