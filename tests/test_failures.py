"""Failure behaviour: nothing overwritten that is not ours, nothing silently reused, limits.

Each test reproduces a defect of issue 14 (item number in the name) through the command
line: exit status 2, one line ``railtrack: error: ...`` naming the problem, no traceback,
and the files on disk as they were.
"""
import json
import shutil

import numpy as np
import pytest

from railtrack.cli import main
from railtrack.errors import ParameterError, StaleFitError
from railtrack.study import columns
from railtrack.track.parameters import DEFAULT_PARAMS, load_parameters

SIM = ["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency", "100",
       "--duration", "0.002", "--step", "1e-5", "--in-process"]


def fails(capsys, argv, *needles):
    """Run the CLI, assert exit 2 and a one-line message holding every needle."""
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2, (code, err)
    assert err.startswith("railtrack: error: ") and len(err.strip().splitlines()) == 1, err
    for n in needles:
        assert n in err, (n, err)
    assert "Traceback" not in err
    return err


@pytest.fixture
def no_work(monkeypatch):
    """Make every long computation fail loudly: a refusal must come before it."""
    def ran(*a, **k):
        raise AssertionError("the computation started before the refusal")
    import railtrack.frequency.causal
    import railtrack.timedomain.cosim
    import railtrack.statespace.fits
    import railtrack.fmu.build
    import railtrack.study
    for mod, name in ((railtrack.fmu.build, "build_fmu"), (railtrack.timedomain.cosim, "simulate"),
                      (railtrack.frequency.causal, "calibrate_all"),
                      (railtrack.statespace.fits, "make_fit"), (railtrack.study, "evaluate"),
                      (railtrack.timedomain.compare, "compare_random"), (railtrack.plots, "paper_figures")):
        monkeypatch.setattr(mod, name, ran)


@pytest.fixture
def models(tmp_path):
    """A private copy of models/ (parameter file, causal laws, fits)."""
    dst = tmp_path / "models"
    shutil.copytree(DEFAULT_PARAMS.parent, dst)
    return dst


import railtrack.timedomain.compare  # noqa: E402  (monkeypatched above)
import railtrack.plots  # noqa: E402


# --- 2: never overwrite what is not ours; atomic writes ---------------------------------

def test_2_foreign_sidecar_is_refused_before_the_run(tmp_path, capsys, no_work):
    side = tmp_path / "causal.json"
    side.write_text('{"variants": {}}\n')
    fails(capsys, SIM + ["--out", str(tmp_path / "causal.csv")], str(side), "not a simulate")
    assert side.read_text() == '{"variants": {}}\n'
    assert not (tmp_path / "causal.csv").exists()


def test_2_foreign_csv_is_refused(tmp_path, capsys, no_work):
    csv = tmp_path / "data.csv"
    csv.write_text("a,b\n1,2\n")
    fails(capsys, SIM + ["--out", str(csv)], str(csv), "exists and is not")
    assert csv.read_text() == "a,b\n1,2\n"


def test_2_and_11_own_sidecar_is_replaced_and_records_what_was_used(tmp_path, capsys):
    out = tmp_path / "run.csv"
    for _ in range(2):  # the second run replaces the first one's files
        assert main(SIM + ["--out", str(out), "--json"]) == 0, capsys.readouterr().err
        capsys.readouterr()
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["railtrack"] == "simulate"
    assert meta["amplitude"] == 1e-6  # the default actually used, not null
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    r = data[:, 4]  # roughness column: a sine of that amplitude
    assert np.max(np.abs(r)) <= 1e-6 * (1 + 1e-9) and np.max(np.abs(r)) > 0.5e-6
    assert not list(tmp_path.glob(".*tmp*"))


def test_2_write_atomic_keeps_the_old_file_on_failure(tmp_path):
    from railtrack.outputs import write_atomic
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    b.write_text("old b")

    def boom(path):
        path.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        write_atomic(a, lambda p: p.write_text("new a"), (b, boom))
    assert a.read_text() == "old a" and b.read_text() == "old b"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt", "b.txt"]


def test_2_foreign_fit_and_causal_files_are_refused(models, capsys, no_work):
    params = str(models / "uic60_cfr.toml")
    (models / "fits" / "soft.json").write_text('{"my": "notes"}\n')
    fails(capsys, ["fit", "--all", "--write", "--params", params], "soft.json",
          "not a state-space fit")
    assert (models / "fits" / "soft.json").read_text() == '{"my": "notes"}\n'
    for text in ("precious\n", '{"railtrack": "simulate", "variants": {}}\n'):
        (models / "causal.json").write_text(text)  # not ours, or ours of another kind
        fails(capsys, ["calibrate-causal", "--write", "--params", params], "causal.json",
              "not a causal")
        assert (models / "causal.json").read_text() == text


def test_2_foreign_study_side_files_are_refused(tmp_path, capsys, no_work):
    out = tmp_path / "s.csv"
    for name in ("s.meta.json", "s.summary.json", "s.png"):
        f = tmp_path / name
        f.write_text("mine\n")
        fails(capsys, ["study", "--samples", "2", "--serial", "--out", str(out)], str(f),
              "exists and is not")
        assert f.read_text() == "mine\n"
        f.unlink()


def test_2_foreign_files_in_output_folders_are_refused(tmp_path, capsys, no_work):
    png = tmp_path / "compare_medium.png"
    png.write_bytes(b"\x89PNG not ours")
    fails(capsys, ["compare", "--pad", "medium", "--out", str(tmp_path)], str(png),
          "exists and is not")
    assert png.read_bytes() == b"\x89PNG not ours"
    report = tmp_path / "report.md"
    report.write_text("my notes\n")
    png.unlink()
    fails(capsys, ["demo", "--out", str(tmp_path)], str(report), "exists and is not")
    assert report.read_text() == "my notes\n"


def test_2_figures_refuse_a_foreign_png_before_drawing(tmp_path, capsys):
    foreign = tmp_path / "fig17_band_spectra.png"
    foreign.write_bytes(b"\x89PNG someone else's")
    fails(capsys, ["figures", "--out", str(tmp_path)], str(foreign), "exists and is not")
    assert [f.name for f in tmp_path.iterdir()] == [foreign.name]  # nothing drawn
    assert foreign.read_bytes() == b"\x89PNG someone else's"


def test_2_figures_do_not_overwrite_a_foreign_png(tmp_path):
    from railtrack.plots import new_figure, save
    own = save(new_figure(1, 1)[0], tmp_path / "own.png")
    save(new_figure(1, 1)[0], own)  # ours: replaced
    foreign = tmp_path / "fig17_band_spectra.png"
    foreign.write_bytes(b"\x89PNG someone else's")
    with pytest.raises(ParameterError, match="exists and is not"):
        save(new_figure(1, 1)[0], foreign)
    assert foreign.read_bytes() == b"\x89PNG someone else's"


# --- 3, 4: a resume trusts nothing it cannot check ----------------------------------------

def _study(capsys, out, n=4, *extra):
    assert main(["study", "--samples", str(n), "--serial", "--seed", "5", "--out", str(out),
                 "--json", *extra]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def test_3_resume_rejects_a_row_cut_inside_its_last_number(tmp_path, capsys):
    out = tmp_path / "s.csv"
    first = _study(capsys, out)
    text = out.read_text()
    # a full disk: the file ends inside the last number of the last row's results
    head, last = text.rstrip("\n").rsplit("\n", 1)
    cells = last.split(",")[:len(columns())]
    out.write_text(head + "\n" + ",".join(cells[:-1] + [cells[-1][:-3]]))
    again = _study(capsys, out)
    assert (again["computed"], again["reused"], again["rejected"]) == (1, 3, 1)
    assert again["results_digest"] == first["results_digest"]
    assert out.read_text() == text  # the cut row replaced, not kept beside the new one


def test_3_a_full_disk_then_a_resume(tmp_path, capsys):
    """The issue's reproduction: a file size limit cuts the table mid-row."""
    import resource
    import subprocess
    import sys
    out = tmp_path / "s.csv"
    argv = ["study", "--samples", "5", "--serial", "--seed", "5", "--json"]
    r = subprocess.run([sys.executable, "-m", "railtrack.cli", *argv, "--out", str(out)],
                       capture_output=True, text=True, timeout=300, preexec_fn=lambda:
                       resource.setrlimit(resource.RLIMIT_FSIZE, (6000, 6000)))
    assert r.returncode == 2 and r.stderr.startswith("railtrack: error: cannot write"), r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "File too large" in r.stderr
    assert out.stat().st_size == 6000 and not out.read_text().endswith("\n")
    again = _study(capsys, out, 5)
    assert again["rejected"] == 1 and again["computed"] + again["reused"] == 5
    ref = _study(capsys, tmp_path / "ref.csv", 5)
    assert again["results_digest"] == ref["results_digest"]


def test_3_resume_rejects_plausible_garbage(tmp_path, capsys):
    out = tmp_path / "s.csv"
    first = _study(capsys, out)
    lines = out.read_text().splitlines(keepends=True)
    cells = lines[2].split(",")
    cells[10] = repr(float(cells[10]) * 1.01)  # a believable but wrong band level
    lines[2] = ",".join(cells)
    cells = lines[3].split(",")
    cells[5] = "nan"
    lines[3] = ",".join(cells)
    lines[4] = "0.0," + lines[4].split(",", 1)[1]  # sample 3's results labelled sample 0
    out.write_text("".join(lines) + "not,a,row\n")
    again = _study(capsys, out)
    assert (again["rejected"], again["computed"], again["reused"]) == (4, 3, 1)
    assert again["results_digest"] == first["results_digest"]


def test_3_rows_of_another_seed_are_rejected(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    first = _study(capsys, a)
    assert main(["study", "--samples", "4", "--serial", "--seed", "6", "--out", str(b),
                 "--json"]) == 0
    capsys.readouterr()
    # seed-6 rows pasted under seed 5's header and settings
    rows_b = b.read_text().splitlines(keepends=True)[1:3]
    lines = a.read_text().splitlines(keepends=True)
    a.write_text("".join(lines[:1] + rows_b + lines[3:]))
    again = _study(capsys, a)
    assert again["rejected"] == 2 and again["computed"] == 2
    assert again["results_digest"] == first["results_digest"]


def test_3_a_non_finite_row_is_not_trusted_even_with_its_checksum(tmp_path):
    from railtrack.study import StudySettings, _line, draw, load_results
    s = StudySettings(seed=2)
    good = [0.0, *draw(s, 0)] + [1.0] * (len(columns()) - 3)
    bad = [1.0, *draw(s, 1)] + [float("nan")] * (len(columns()) - 3)
    out = tmp_path / "t.csv"
    out.write_text(",".join(columns() + ["check"]) + "\n" + _line(s, good) + _line(s, bad))
    assert list(load_results(out, s)) == [0]
    assert list(load_results(out, StudySettings(seed=3))) == []  # other settings


def test_3_a_table_of_an_earlier_version_is_refused(tmp_path, capsys):
    out = tmp_path / "old.csv"
    out.write_text(",".join(columns()) + "\n")
    fails(capsys, ["study", "--samples", "2", "--serial", "--out", str(out)], "earlier")
    assert out.read_text() == ",".join(columns()) + "\n"


def test_4_resume_without_meta_is_refused(tmp_path, capsys):
    out = tmp_path / "s.csv"
    _study(capsys, out, 2)
    out.with_suffix(".meta.json").unlink()
    text = out.read_text()
    fails(capsys, ["study", "--samples", "2", "--serial", "--seed", "5", "--out", str(out)],
          "s.meta.json", "remove")
    assert out.read_text() == text


# --- 5: outputs checked before the work ----------------------------------------------------

@pytest.mark.parametrize("argv,needle", [
    (SIM + ["--out", "{tmp}/folder.csv"], "is a folder"),
    (SIM + ["--out", "{tmp}/missing/x.csv"], "does not exist"),
    (SIM + ["--out", "/sys/x.csv"], "cannot write"),
    (["study", "--samples", "2", "--serial", "--out", "{tmp}/folder.csv"], "is a folder"),
    (["study", "--samples", "2", "--serial", "--out", "{tmp}/missing/x.csv"], "does not exist"),
    (["study", "--samples", "2", "--serial", "--out", "/sys/x.csv"], "cannot write"),
    (["compare", "--pad", "soft", "--out", "{tmp}/file"], "not a folder"),
    (["figures", "--out", "{tmp}/file"], "not a folder"),
    (["demo", "--out", "/sys/demo"], "cannot create"),
])
def test_5_outputs_are_checked_before_the_work(tmp_path, capsys, no_work, argv, needle):
    (tmp_path / "folder.csv").mkdir()
    (tmp_path / "file").write_text("x")
    fails(capsys, [a.replace("{tmp}", str(tmp_path)) for a in argv], needle)


def test_5_calibrate_causal_write_without_causal_file(models, capsys, no_work):
    path = models / "uic60_cfr.toml"
    path.write_text(path.read_text().replace('causal_file = "causal.json"', ""))
    fails(capsys, ["calibrate-causal", "--write", "--params", str(path)],
          "damping.causal_file")


# --- 9: sizes are bounded ------------------------------------------------------------------

@pytest.mark.parametrize("argv,needle", [
    (["equilibrium", "--pad", "soft", "--profile", "100000000"],
     "--profile must be an integer in 0..100000"),
    (["equilibrium", "--pad", "soft", "--profile", "-1"], "--profile"),
    (["equilibrium", "--pad", "soft", "--profile", "3", "--x-max", "nan"], "--x-max"),
    (["receptance", "--pad", "soft", "--fmin", "1", "--fmax", "9", "--n", "1000000000"],
     "--n must be an integer in 1..100000"),
    (["frf", "--pad", "soft", "--fmin", "1", "--fmax", "9", "--n", "200000"], "--n"),
    (["study", "--samples", "1000000000", "--serial", "--out", "{tmp}/s.csv"], "--samples"),
    (["study", "--samples", "2", "--workers", "0", "--out", "{tmp}/s.csv"], "--workers"),
    (["study", "--samples", "2", "--workers", "100000", "--out", "{tmp}/s.csv"], "--workers"),
    (["study", "--samples", "2", "--seed", "-1", "--serial", "--out", "{tmp}/s.csv"], "--seed"),
    (SIM[:4] + ["random", "--seed", "-4", "--duration", "0.01", "--step", "1e-5",
                "--in-process", "--out", "{tmp}/r.csv"], "--seed"),
    (SIM[:-5] + ["--duration", "1e6", "--step", "1e-5", "--in-process", "--out", "{tmp}/r.csv"],
     "steps"),
    (["compare", "--pad", "soft", "--seed", "-1", "--out", "{tmp}/c"], "--seed"),
    (["compare", "--pad", "soft", "--window", "1e6", "--out", "{tmp}/c"], "steps"),
])
def test_9_limits(tmp_path, capsys, no_work, argv, needle):
    fails(capsys, [a.replace("{tmp}", str(tmp_path)) for a in argv], needle)


# --- 10: paths in a parameter file stay in its folder ----------------------------------------

def test_10_causal_file_that_is_a_folder(models, capsys):
    path = models / "uic60_cfr.toml"
    path.write_text(path.read_text().replace('causal_file = "causal.json"', 'causal_file = "fits"'))
    fails(capsys, ["receptance", "--pad", "soft", "--fmin", "10", "--fmax", "20", "--n", "2",
                   "--params", str(path)], "causal damping file", "unreadable")


@pytest.mark.parametrize("value", ["../causal.json", "/etc/passwd", "sub/../../x.json"])
def test_10_causal_file_outside_the_folder_is_refused(models, capsys, value):
    path = models / "uic60_cfr.toml"
    path.write_text(path.read_text().replace('causal_file = "causal.json"',
                                             f'causal_file = "{value}"'))
    with pytest.raises(ParameterError, match="damping.causal_file"):
        load_parameters(path)
    fails(capsys, ["equilibrium", "--pad", "soft", "--params", str(path)],
          "damping.causal_file", "inside")


def test_10_causal_file_in_a_subfolder_is_fine(models):
    (models / "laws").mkdir()
    shutil.copy(models / "causal.json", models / "laws" / "c.json")
    path = models / "uic60_cfr.toml"
    path.write_text(path.read_text().replace('causal_file = "causal.json"',
                                             'causal_file = "laws/c.json"'))
    assert load_parameters(path).causal_path == (models / "laws" / "c.json").resolve()


# --- 11: --amplitude only where it is used ---------------------------------------------------

@pytest.mark.parametrize("kind", ["random", "defect"])
def test_11_amplitude_without_harmonic_roughness_is_refused(tmp_path, capsys, no_work, kind):
    fails(capsys, ["simulate", "--pad", "medium", "--roughness", kind, "--amplitude", "1e-5",
                   "--duration", "0.01", "--step", "1e-5", "--in-process",
                   "--out", str(tmp_path / "x.csv")], "--amplitude", "harmonic")


# --- 12: an edit makes stale only what depends on it ----------------------------------------

@pytest.mark.parametrize("old,new", [("A = 4.032e-7", "A = 8e-7"),
                                     ("[wheel]\nmass = 1307.5211027447444",
                                      "[wheel]\nmass = 1200.0")])
def test_12_an_edit_stales_only_what_depends_on_it(models, capsys, old, new):
    path = models / "uic60_cfr.toml"
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    p = ["--params", str(path)]
    # equilibrium and hysteretic receptance do not use the causal laws: they run
    assert main(["equilibrium", "--pad", "soft", "--json", *p]) == 0
    assert main(["receptance", "--pad", "soft", "--fmin", "10", "--fmax", "20", "--n", "2",
                 "--json", *p]) == 0
    capsys.readouterr()
    # the causal laws were calibrated with the wheel and the roughness: stale, and said so
    fails(capsys, ["receptance", "--pad", "soft", "--fmin", "10", "--fmax", "20", "--n", "2",
                   "--damping", "causal", *p], "calibrate-causal")
    with pytest.raises(StaleFitError, match="calibrate-causal"):
        from railtrack.statespace.fits import load_fit
        load_fit(load_parameters(path), "medium")


def test_12_edits_nothing_depends_on_keep_laws_and_fits(models, capsys):
    from railtrack.statespace.fits import load_fit
    path = models / "uic60_cfr.toml"
    text = path.read_text()
    path.write_text(text.replace('name = "uic60_cfr"', 'name = "my copy"')
                    .replace("paper: 160 km/h", "paper: 160 km/h (checked)"))
    p = load_parameters(path)
    assert p.causal  # the laws are still valid
    ref = load_parameters()
    assert load_fit(p, "medium")["A"] == load_fit(ref, "medium")["A"]
    # a change of the laws themselves makes the fits stale (they were made from them)
    doc = json.loads((models / "causal.json").read_text())
    doc["variants"]["medium"]["pad"]["g"][1] *= 1.1
    (models / "causal.json").write_text(json.dumps(doc))
    with pytest.raises(StaleFitError, match="fit --all --write"):
        load_fit(load_parameters(path), "medium")
