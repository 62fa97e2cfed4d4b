"""The pad-variability study: summary statistics against direct computation on synthetic
rows with known answers, the sampling law, the limits of the band, Dask equals serial,
resume, bad input."""
import json

import numpy as np
import pytest

from railtrack.cli import main
from railtrack.errors import ParameterError
from railtrack.frequency.spectra import band_spectra, level_name
from railtrack.study import (BANDS, QUANTITIES, StudySettings, columns, draw, evaluate,
                             load_results, results_digest, run_study, summarise)
import reference as R

P = R.read_toml()
T = R.Track(P)
ISO_1683 = {"contact_force_rms": 1e-6, "wheel_velocity_rms": 1e-9, "rail_velocity_rms": 1e-9}


def _synthetic_rows(n=21, seed=5, loads=None):
    """Rows whose band levels are exactly c + a ln k_e + b ln k_r (dB), per band and quantity,
    with known a, b: the sensitivities are a ln 1.1 and b ln 1.1 dB per +10 %.

    ``loads=(LO, HI)``: rows with a load column F uniform in [LO, HI] and levels with
    g ln F added, ``truth[q]`` then ``(a ln 1.1, b ln 1.1, g)``."""
    rng = np.random.default_rng(seed)
    ke = 3e7 * np.exp(rng.uniform(-0.4, 0.4, n))
    kr = 2.5e8 * np.exp(rng.uniform(-0.1, 0.1, n))
    F = None if loads is None else rng.uniform(*loads, n)
    nb = len(BANDS)
    truth, rows = {}, {}
    levels = {}
    for k, q in enumerate(QUANTITIES):
        a = np.linspace(-1.0, 2.0, nb) + k
        b = np.linspace(3.0, -4.0, nb) - k
        c = np.linspace(100.0, 60.0, nb)
        levels[q] = c + np.outer(np.log(ke), a) + np.outer(np.log(kr), b)  # (n, nb) dB
        truth[q] = (a * np.log(1.1), b * np.log(1.1))
        if F is not None:
            g = np.linspace(-2.0, 5.0, nb) * (k + 1)
            levels[q] = levels[q] + np.outer(np.log(F), g)
            truth[q] += (g,)
    for i in range(n):
        row = [float(i), 0.5, 0.5, *([] if F is None else [F[i]]), ke[i], kr[i], 1.3e-3, 0.9,
               0.02]
        for q in QUANTITIES:  # rms values, then the same as levels dB re ISO 1683
            row += list(10 ** (levels[q][i] / 20))
        for q in QUANTITIES:
            row += list(levels[q][i] - 20 * np.log10(ISO_1683[q]))
        rows[i] = row
    return rows, levels, truth


def test_summary_statistics_on_rows_with_known_answers():
    """n = 21 rows: the 5th, 50th and 95th percentiles (linear interpolation) are exactly the
    2nd, 11th and 20th smallest values; spread is their level difference; the sensitivities
    are the slopes the rows were built with."""
    rows, levels, truth = _synthetic_rows()
    assert len(columns()) == len(rows[0])
    sm = summarise(rows)
    assert np.array_equal(sm["band_centre"], BANDS)
    for q in QUANTITIES:
        v = np.sort(10 ** (levels[q] / 20), axis=0)
        for name, k in (("p5", 1), ("p50", 10), ("p95", 19)):
            err = R.max_rel(sm[f"{q}_{name}"], v[k])  # measured 0
            assert err <= 1e-14, f"{q}_{name} off by {err:.2e}"
        lv = np.sort(levels[q], axis=0)
        lq = q.removesuffix("_rms") + "_level"  # percentiles of the level re ISO 1683
        for name, k in (("p5", 1), ("p50", 10), ("p95", 19)):
            e_l = np.max(np.abs(sm[f"{lq}_{name}"] - (lv[k] - 20 * np.log10(ISO_1683[q]))))
            assert e_l <= 2.8e-13, f"{lq}_{name} off by {e_l:.2e} dB"  # measured ≤ 5.7e-14
        spread = lv[19] - lv[1]
        e_s = np.max(np.abs(sm[f"{q}_spread_db"] - spread))  # measured ≤ 1.4e-14 dB
        assert e_s <= 7e-14, f"{q} spread off by {e_s:.2e} dB"
        for key, want in zip(("elastic", "rigid"), truth[q]):
            e = np.max(np.abs(sm[f"{q}_sens_{key}_db"] - want))  # measured ≤ 1.2e-14 dB
            assert e <= 6e-14, f"{q} sensitivity to the {key} part off by {e:.2e} dB/10 %"


def test_sampling_law_and_independent_ends():
    """t = 1/2 + width (U − 1/2), U from default_rng([seed, i]), one U for each end; over
    4000 samples the two ends are uncorrelated and uniform (Kolmogorov–Smirnov)."""
    from scipy.stats import kstest, pearsonr
    s = StudySettings(seed=7, width=0.5)
    for i in (0, 12, 999):
        u = np.random.default_rng([7, i]).uniform(size=2)
        assert draw(s, i) == tuple(0.5 + 0.5 * (u - 0.5)), i
    assert draw(s, 12) != draw(s, 13) and draw(s, 12) != draw(StudySettings(seed=8, width=0.5), 12)
    t = np.array([draw(StudySettings(seed=3, width=0.8), i) for i in range(4000)])
    r = pearsonr(t[:, 0], t[:, 1])
    assert r.pvalue > 0.01, f"ends correlated: r = {r.statistic:.3f}"
    for k in (0, 1):
        ks = kstest((t[:, k] - 0.1) / 0.8, "uniform")
        assert ks.pvalue > 0.01, (k, ks)


@pytest.mark.parametrize("t_lo,t_hi", [(0.2, 0.9), (0.9, 0.2)])
def test_sample_row_is_the_drawn_pad(params, t_lo, t_hi):
    """A row's bilinear fit is that of u = u_soft + θ(Q)(u_stiff − u_soft),
    θ = t_lo + (t_hi − t_lo) tanh(Q/10 kN), fitted in the test from the file's curves."""
    row = dict(zip(columns(), _row_at(params, t_lo, t_hi)))

    def u(Q):
        th = t_lo + (t_hi - t_lo) * np.tanh(Q / 1e4)
        us = R.pad_deflection(P, "soft", Q)
        return us + th * (R.pad_deflection(P, "stiff", Q) - us)

    ke, kr, _, _ = R.bilinear_fit(u, T.q_max, T.n)
    err = max(abs(row["k_elastic"] / ke - 1), abs(row["k_rigid"] / kr - 1))  # measured ≤ 2.9e-9
    assert err <= 1.5e-8, f"row stiffnesses off by {err:.2e}"


@pytest.mark.parametrize("name,t", [("soft", 0.0), ("medium", 0.5), ("stiff", 1.0)])
def test_limits_reproduce_the_single_variant_results(params, name, t):
    row = dict(zip(columns(), _row_at(params, t, t)))
    ref = band_spectra(params, name)
    worst = 0.0
    for q in QUANTITIES:
        got = np.array([row[c] for c in columns() if c.startswith(q)])
        worst = max(worst, R.max_rel(got, getattr(ref, q)))
    # measured 0 (soft, medium), 2.4e-10 (stiff: MixedPad at t = 1 vs the stiff curve)
    assert worst <= 1.2e-9, f"band levels differ by {worst:.2e}"
    # the same curve through another floating-point path (MixedPad at t = 0 or 1)
    e = abs(row["k_rigid"] / params.variant(name).law.pad.k_rigid - 1)  # measured ≤ 1.6e-10
    assert e <= 8e-10, e


def _row_at(params, t_lo, t_hi):
    """A study row for a pad fixed at band positions (t_lo, t_hi)."""
    from railtrack import study
    s = StudySettings(seed=0, width=1.0)
    orig = study.draw
    study.draw = lambda settings, i: (t_lo, t_hi)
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


def test_settings_mismatch_and_bad_input(params, tmp_path):
    path = tmp_path / "a.csv"
    run_study(params, 2, path, StudySettings(seed=1), serial=True)
    before = path.read_text()
    with pytest.raises(ParameterError, match=r"made with other settings \(seed\)"):
        run_study(params, 2, path, StudySettings(seed=2), serial=True)
    assert path.read_text() == before  # nothing overwritten
    with pytest.raises(ParameterError, match=r"--width must be in \(0, 1\], got 0.0"):
        StudySettings(width=0.0)
    with pytest.raises(ParameterError, match=r"--width must be in \(0, 1\], got 1.5"):
        StudySettings(width=1.5)
    with pytest.raises(ParameterError, match=r"--samples must be an integer in 1\.\.100000 .*got 0"):
        run_study(params, 0, tmp_path / "b.csv", StudySettings(), serial=True)


def test_settings_file_of_a_removed_table_does_not_block_a_new_study(params, tmp_path):
    """Removing the table to start again with other settings (e.g. another --load-range)
    must work: the settings file left beside it describes no rows."""
    path = tmp_path / "a.csv"
    run_study(params, 1, path, StudySettings(seed=1), serial=True)
    path.unlink()
    rows, computed, reused = run_study(params, 1, path, StudySettings(seed=2), serial=True)
    assert (computed, reused) == (1, 0)
    meta = json.loads(path.with_suffix(".meta.json").read_text())
    assert meta["seed"] == 2
    # with the table present the mismatch is still refused
    with pytest.raises(ParameterError, match=r"made with other settings \(seed\)"):
        run_study(params, 1, path, StudySettings(seed=3), serial=True)


@pytest.mark.parametrize("argv,needle", [
    (["--samples", "0"], "--samples must be an integer in 1..100000"),
    (["--samples", "-3"], "--samples must be an integer in 1..100000"),
    (["--samples", "2", "--width", "0"], "--width must be in (0, 1], got 0.0"),
    (["--samples", "2", "--width", "1.2"], "--width must be in (0, 1], got 1.2"),
    (["--samples", "2", "--scheduler", "tcp://127.0.0.1:9"],
     "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"),
])
def test_study_cli_errors(tmp_path, capsys, argv, needle):
    code = main(["study", "--out", str(tmp_path / "x.csv"), *argv])
    out, err = capsys.readouterr()
    assert code == 2, (code, err)
    assert err.startswith("railtrack: error: ") and needle in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and out == ""
    assert not (tmp_path / "x.csv").exists() or needle.startswith("cannot reach")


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


# --- the wheel load as a sampled variable (study --load-range LO HI) --------------------

LOADS = (40e3, 140e3)


def _level_columns(row, cols, q):
    lq = q.removesuffix("_rms") + "_level"
    return np.array([v for c, v in zip(cols, row) if c.startswith(lq + "_")])


def test_load_draw_is_a_third_uniform_of_the_same_stream():
    """F = LO + (HI − LO) U₃, U₃ the third uniform of default_rng([seed, i]); t_lo, t_hi
    are those drawn without a load range; over 4000 samples F is uniform on [LO, HI]
    (Kolmogorov–Smirnov) and uncorrelated with either band position."""
    from scipy.stats import kstest, pearsonr
    s0, s = StudySettings(seed=7, width=0.5), StudySettings(seed=7, width=0.5, load_range=LOADS)
    for i in (0, 12, 999):
        u = np.random.default_rng([7, i]).uniform(size=3)
        assert draw(s, i) == (*draw(s0, i), LOADS[0] + (LOADS[1] - LOADS[0]) * u[2]), i
    d = np.array([draw(StudySettings(seed=3, width=0.8, load_range=LOADS), i)
                  for i in range(4000)])
    ks = kstest((d[:, 2] - LOADS[0]) / (LOADS[1] - LOADS[0]), "uniform")
    assert ks.pvalue > 0.01, ks
    for k in (0, 1):
        r = pearsonr(d[:, k], d[:, 2])
        assert r.pvalue > 0.01, f"load correlated with band end {k}: r = {r.statistic:.3f}"
    assert columns(True)[:4] == ["sample", "t_lo", "t_hi", "load"]
    assert columns(True)[4:] == columns()[3:]


@pytest.mark.parametrize("seed,i", [(2, 0), (2, 5)])
def test_sample_row_equals_spectrum_at_its_load(params, seed, i):
    """A row recomputed as `railtrack spectrum --load F` and `equilibrium --load F` would
    for that pad: band rms, levels, w0 and zone lengths at the row's own load."""
    from railtrack.track.characteristics import MixedPad
    from railtrack.track.equilibrium import equilibrium_of
    s = StudySettings(seed=seed, width=1.0, load_range=LOADS)
    row = dict(zip(columns(True), evaluate(params, s, i)))
    u = np.random.default_rng([seed, i]).uniform(size=3)
    F = LOADS[0] + (LOADS[1] - LOADS[0]) * u[2]
    assert (row["t_lo"], row["t_hi"], row["load"]) == (u[0], u[1], F)
    pad = MixedPad(params.soft, params.stiff, u[0], name="ref", t_high=u[1])
    ref = band_spectra(params, pad, load=F)
    eq = equilibrium_of(params, pad, F)
    worst = max(R.max_rel(np.array([row[f"{q}_{c:.1f}"] for c in BANDS]), getattr(ref, q))
                for q in QUANTITIES)
    # measured 0: the same functions at the same load (the plumbing of the load is checked)
    assert worst <= 1e-14, f"band rms differ from spectrum --load by {worst:.2e}"
    for k in ("w0", "l1", "l2"):  # measured equal
        assert row[k] == pytest.approx(getattr(eq, k), rel=1e-14, abs=0), k
    # and the load matters: today's row for the same pad (at 100 kN) differs
    today = dict(zip(columns(), evaluate(params, StudySettings(seed=seed, width=1.0), i)))
    assert abs(row["w0"] / today["w0"] - 1) > 0.05, (row["w0"], today["w0"])


def test_light_load_row_is_the_linear_track_closed_form(params):
    """Below the first transition the foundation is linear: w0 = F / (8 EI β³) with
    β⁴ = k1 / (4 EI), k1 of the medium pad's trilinear law fitted in the test; no zones."""
    from railtrack import study
    law = R.trilinear(P, "medium")
    beta = (law["k1"] / (4 * T.EI)) ** 0.25
    F = 25e3
    assert F / (8 * T.EI * beta ** 3) < law["w12"]  # the linear regime, checked
    orig = study.draw
    study.draw = lambda settings, i: (0.5, 0.5, F)
    try:
        row = dict(zip(columns(True), evaluate(params, StudySettings(load_range=(20e3, 30e3)), 0)))
    finally:
        study.draw = orig
    err = abs(row["w0"] / (F / (8 * T.EI * beta ** 3)) - 1)  # measured 1.7e-9 (the fits)
    assert err <= 8e-9, f"light-load w0 off the closed form by {err:.2e}"
    assert (row["l1"], row["l2"]) == (0.0, 0.0)


def test_fixed_load_range_at_the_sets_load_is_todays_study(params, tmp_path):
    """LO = HI = the set's load: every row is today's row with the load column added (exact),
    the summary's pad statistics are today's and no load slope is reported."""
    n = 6
    s0 = StudySettings(seed=4, width=0.7)
    sF = StudySettings(seed=4, width=0.7, load_range=(params.load, params.load))
    today = run_study(params, n, tmp_path / "a.csv", s0, serial=True)[0]
    fixed = run_study(params, n, tmp_path / "b.csv", sF, serial=True)[0]
    for i in range(n):
        assert fixed[i][3] == params.load
        assert fixed[i][:3] + fixed[i][4:] == today[i], i
    a, b = summarise(today), summarise(fixed)
    assert set(b) == set(a) | {"load_min", "load_max"}
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_summary_load_slope_on_rows_with_known_answers():
    """Rows built with a known dB per ln F slope g: sens_load_db = g ln 1.1, load_span_db =
    g ln(F_max / F_min), the sampled extremes reported."""
    rows, _, truth = _synthetic_rows(23, 6, loads=LOADS)
    assert len(rows[0]) == len(columns(True))
    F = np.array([rows[i][3] for i in rows])
    sm = summarise(rows)
    assert (sm["load_min"], sm["load_max"]) == (F.min(), F.max())
    for q in QUANTITIES:
        g = truth[q][2]
        for key, want in zip(("elastic", "rigid"), truth[q]):  # the pads' slopes still exact
            e = np.max(np.abs(sm[f"{q}_sens_{key}_db"] - want))  # measured ≤ 1.9e-14 dB
            assert e <= 7e-14, f"{q} sensitivity to the {key} part off by {e:.2e} dB/10 %"
        e = np.max(np.abs(sm[f"{q}_sens_load_db"] - g * np.log(1.1)))  # measured 7.4e-15
        assert e <= 3.7e-14, f"{q} load slope off by {e:.2e} dB/10 %"
        e = np.max(np.abs(sm[f"{q}_load_span_db"] - g * np.log(F.max() / F.min())))
        assert e <= 4.8e-13, f"{q} load span off by {e:.2e} dB"  # measured 9.6e-14


def test_summary_load_quartiles_of_a_step_in_load():
    """Levels c + D [F > median F] (24 rows, distinct loads), the heaviest sample 20 D
    further out (an outlier medians ignore): the lower two load quartiles sit D/2 below the
    overall median (c + D/2), the upper two D/2 above; the edges are the loads' 0, 25, 50,
    75, 100 % percentiles."""
    n = 24
    rows, _, _ = _synthetic_rows(n, 6, loads=LOADS)
    F = np.array([rows[i][3] for i in range(n)])
    nb = len(BANDS)
    c, D = np.linspace(90.0, 70.0, nb), np.linspace(-3.0, 6.0, nb)
    start = len(columns(True)) - 2 * len(QUANTITIES) * nb
    for i in range(n):
        L = c + D * (F[i] > np.median(F)) + 20 * D * (F[i] == F.max())
        for k, q in enumerate(QUANTITIES):  # the rms columns the summary reads
            rows[i][start + k * nb:start + (k + 1) * nb] = list(ISO_1683[q] * 10 ** (L / 20))
    sm = summarise(rows)
    srt = np.sort(F)
    pos = np.array([0, 0.25, 0.5, 0.75, 1.0]) * (n - 1)  # linear-interpolation percentiles
    edges = srt[np.floor(pos).astype(int)] + (pos % 1) * (srt[np.ceil(pos).astype(int)]
                                                         - srt[np.floor(pos).astype(int)])
    assert np.max(np.abs(sm["load_bin_edges"] / edges - 1)) <= 1e-15
    want = np.outer([-0.5, -0.5, 0.5, 0.5], D)
    for q in QUANTITIES:
        e = np.max(np.abs(sm[f"{level_name(q)}_by_load_db"] - want))  # measured 8.9e-15 dB
        assert e <= 4.4e-14, f"{q} level by load quartile off by {e:.2e} dB"


def test_summary_load_slope_is_the_derivative_of_the_fixed_load_spectrum(params, tmp_path):
    """Narrow band (width 2 %) and narrow load range (100 kN ± 2 %): the fitted dB per +10 %
    load tends to ln 1.1 · dL/dln F of the medium pad, here by central differences of two
    fixed-load spectra (`spectrum --load`)."""
    Q, h = params.load, 0.02
    s = StudySettings(seed=9, width=0.02, load_range=(Q * (1 - h), Q * (1 + h)))
    sm = summarise(run_study(params, 10, tmp_path / "n.csv", s, serial=True)[0])
    up, dn = (band_spectra(params, "medium", load=Q * (1 + x)).levels() for x in (h, -h))
    worst = 0.0
    for q in QUANTITIES:
        lq = level_name(q)
        ref = (up[lq] - dn[lq]) / np.log((1 + h) / (1 - h)) * np.log(1.1)
        err = np.max(np.abs(sm[f"{q}_sens_load_db"] - ref)) / np.max(np.abs(ref))
        worst = max(worst, err)
    # measured 2.0e-3 (0.19 dB/10 % the largest slope): curvature in ln F, the pads' spread
    assert worst <= 0.01, f"load slope off the derivative by {worst:.2e} of its largest value"


def test_load_range_resume_dask_and_mismatch(params, tmp_path):
    """With a load range: Dask equals serial, a cut table resumes to the same digest, and a
    resume with another load range, or none, is refused with nothing overwritten."""
    s = StudySettings(seed=3, width=0.8, load_range=LOADS)
    path = tmp_path / "s.csv"
    serial = run_study(params, 6, path, s, serial=True)[0]
    dask = run_study(params, 6, tmp_path / "d.csv", s, workers=2)[0]
    assert results_digest(serial, 6) == results_digest(dask, 6)
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:4]) + lines[4][:50])
    resumed, computed, reused = run_study(params, 6, path, s, serial=True)
    assert (computed, reused) == (3, 3)
    assert results_digest(resumed, 6) == results_digest(serial, 6)
    before = path.read_text()
    for other in (StudySettings(seed=3, width=0.8, load_range=(40e3, 130e3)),
                  StudySettings(seed=3, width=0.8)):
        with pytest.raises(ParameterError, match=r"made with other settings \(load_range\)"):
            run_study(params, 6, path, other, serial=True)
        assert path.read_text() == before
    today = tmp_path / "t.csv"
    run_study(params, 1, today, StudySettings(seed=3, width=0.8), serial=True)
    with pytest.raises(ParameterError, match=r"made with other settings \(load_range\)"):
        run_study(params, 1, today, s, serial=True)


def test_sample_beyond_the_limit_at_hi_is_refused_with_its_reason(params):
    """A drawn pad whose rail displacement at HI passes its applicability limit: the sample
    fails naming --load-range HI, the sample and the pad's limit; at the reported limit the
    pad is within, 100 N above it beyond."""
    import re
    from railtrack.track.characteristics import MixedPad
    from railtrack.track.equilibrium import solve_equilibrium
    s = StudySettings(seed=1, width=1.0, load_range=(50e3, 160e3))
    with pytest.raises(ParameterError, match=r"--load-range HI = 160000 N is beyond the "
                       r"applicability limit of sample 3's pad") as exc:
        evaluate(params, s, 3)
    limit = float(re.search(r"\((\d+) N, where", str(exc.value)).group(1))
    t_lo, t_hi, _ = draw(s, 3)
    v = params.variant(MixedPad(params.soft, params.stiff, t_lo, name="ref", t_high=t_hi))
    w = [solve_equilibrium(v.law, params.EI, F).w0 for F in (limit, limit + 100)]
    assert w[0] <= v.w_limit < w[1], (limit, w, v.w_limit)


@pytest.mark.parametrize("argv,needle", [
    (["--load-range", "40e3", "30e3"], "--load-range LO HI must be finite loads with 0 < LO "
     "<= HI (N), got 40000.0 30000.0"),
    (["--load-range", "0", "30e3"], "--load-range LO HI must be finite loads with 0 < LO <= HI "
     "(N), got 0.0 30000.0"),
    (["--load-range", "1e3", "inf"], "must be finite loads with 0 < LO <= HI (N), got 1000.0 inf"),
    (["--load-range", "40e3", "150e3"], "--load-range HI = 150000 N is beyond the "
     "applicability limit of the pad at band position t_lo 0.5, t_hi 0 (141500 N"),
    (["--load-range", "40e3", "150e3", "--width", "0.5"], "allowed with --width 0.5: "
     "0 < LO <= HI <= 1421"),
    (["--load-range", "40e3"], "argument --load-range: expected 2 arguments"),
])
def test_study_cli_load_range_errors(tmp_path, capsys, monkeypatch, argv, needle):
    """Refused before any sample (evaluate made to fail), exit 2, one line, nothing written."""
    import railtrack.study

    def ran(*a, **k):
        raise AssertionError("a sample started before the refusal")
    monkeypatch.setattr(railtrack.study, "evaluate", ran)
    try:
        code = main(["study", "--samples", "2", "--serial", "--out", str(tmp_path / "x.csv"),
                     *argv])
    except SystemExit as exc:  # argparse's own refusals (a missing value)
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2, (code, err)
    assert err.startswith("railtrack: error: ") and needle in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and out == ""
    assert list(tmp_path.iterdir()) == []


def test_study_cli_load_range_json(tmp_path, capsys):
    out = tmp_path / "study.csv"
    argv = ["study", "--samples", "5", "--serial", "--seed", "4", "--load-range", "40e3",
            "140e3", "--out", str(out), "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["load_range"] == [40e3, 140e3] and doc["computed"] == 5
    rows = load_results(out)
    assert all(40e3 <= r[3] <= 140e3 for r in rows.values())
    assert doc["results_digest"] == results_digest(rows, 5)
    summary = json.loads(out.with_suffix(".summary.json").read_text())["summary"]
    assert len(summary["contact_force_rms_sens_load_db"]) == len(BANDS)
    assert np.shape(summary["rail_velocity_level_by_load_db"]) == (4, len(BANDS))
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["reused"] == 5 and again["results_digest"] == doc["results_digest"]


def test_study_plot_draws_the_load_slope_beside_the_pads(tmp_path):
    """Panel b carries the wheel-load slope of force and rail (dB per +10 %), at the
    values the summary holds (synthetic rows with known slopes)."""
    pytest.importorskip("matplotlib", reason="plots extra absent (.ci/run installs it)")
    import matplotlib.pyplot as plt
    from railtrack.plots import plot_study
    rows, _, truth = _synthetic_rows(23, 6, loads=LOADS)
    captured = {}
    real_close = plt.close
    plt.close = lambda fig=None: captured.setdefault("fig", fig)
    try:
        plot_study(summarise(rows), tmp_path / "s.png")
    finally:
        plt.close = real_close
    ax = captured["fig"].axes[1]
    lines = {ln.get_label(): ln.get_ydata() for ln in ax.get_lines()}
    for q, short in (("contact_force_rms", "force"), ("rail_velocity_rms", "rail")):
        e = np.max(np.abs(lines[f"{short}, wheel load"] - truth[q][2] * np.log(1.1)))
        assert e <= 3.7e-14, f"{short} load slope drawn off by {e:.2e} dB"  # measured ≤ 7e-15
    assert "wheel load" in ax.get_title()
    quart = captured["fig"].axes[2]  # panel c: the force level by load quartile
    e = max(np.max(np.abs(ln.get_ydata() - want)) for ln, want in
            zip(quart.get_lines(), summarise(rows)["contact_force_level_by_load_db"]))
    assert e == 0.0, f"quartile curves drawn off by {e:.2e} dB"
    real_close(captured["fig"])
