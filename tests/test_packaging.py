"""A regular install: data in the wheel, one place that finds them, extras, --version."""
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

import railtrack
from railtrack.fmu import build as fmu
from railtrack import resources
from railtrack.track import parameters as track
from railtrack.cli import main
from railtrack.extras import EXTRA_OF, MissingExtraError, missing_extra_message, need

REPO = Path(__file__).resolve().parent.parent
OPTIONAL = ("matplotlib", "fmpy", "pythonfmu", "dask", "distributed", "tqdm", "control")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# --- one place for the data ----------------------------------------------------------------

def test_source_tree_uses_the_top_level_folders():
    assert resources.SOURCE_TREE
    assert resources.MODELS_DIR == REPO / "models" and resources.FMU_SRC == REPO / "fmu_src"
    assert track.DEFAULT_PARAMS == resources.DEFAULT_PARAMS == REPO / "models" / "uic60_cfr.toml"
    assert fmu.SLAVE_SOURCE == REPO / "fmu_src" / "railtrack_fmu.py"
    assert fmu.DEFAULT_OUT == REPO / "fmu_build"


def test_no_module_but_resources_locates_the_data():
    # every other module asks resources.py (so an installed package finds its copies)
    offenders = [p.name for p in (REPO / "railtrack").glob("*.py") if p.name != "resources.py"
                 and re.search(r"__file__|parent\.parent", p.read_text())]
    assert offenders == []


# --- version --------------------------------------------------------------------------------

def test_version_is_one_source(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    out = capsys.readouterr().out
    assert exc.value.code == 0 and out.strip() == f"railtrack {railtrack.__version__}"
    # the installed metadata and the citation file carry the same version
    assert metadata.version("railtrack") == railtrack.__version__
    cff = (REPO / "CITATION.cff").read_text()
    assert re.search(r"^version: (\S+)$", cff, re.M).group(1) == railtrack.__version__
    conf = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert "version" in conf["project"]["dynamic"]


def test_ci_runs_the_readme_test_command_verbatim():
    readme = (REPO / "README.md").read_text()
    (cmd,) = [ln.strip() for ln in readme.splitlines()
              if ln.startswith("    ") and "pytest" in ln and "pip install" in ln]
    assert cmd in (REPO / ".ci" / "run").read_text()


def test_citation_and_license():
    cff = (REPO / "CITATION.cff").read_text()
    assert cff.startswith("cff-version: 1.2.0")
    assert "doi: 10.3390/ma16041531" in cff and "preferred-citation:" in cff
    assert "MIT License" in (REPO / "LICENSE").read_text()
    conf = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert conf["project"]["license"] == {"text": "MIT"}


# --- extras ---------------------------------------------------------------------------------

def test_core_dependencies_are_numpy_and_scipy_only():
    conf = tomllib.loads((REPO / "pyproject.toml").read_text())
    names = [re.match(r"[A-Za-z0-9_.-]+", d).group(0) for d in conf["project"]["dependencies"]]
    assert names == ["numpy", "scipy"]
    extras = conf["project"]["optional-dependencies"]
    assert {"fmu", "plots", "study", "all", "test"} <= set(extras)
    # every optional module the code imports lazily is in the extra the messages name
    for module, extra in EXTRA_OF.items():
        pkg = {"distributed": "dask[distributed]"}.get(module, module)
        assert any(d.startswith(pkg) for d in extras[extra]), (module, extra)


def test_core_commands_run_without_any_optional_package():
    # a fresh interpreter where every optional package is absent
    code = (f"import sys\nfor m in {OPTIONAL!r}: sys.modules[m] = None\n"
            "import railtrack\nfrom railtrack.cli import main\n"
            "for argv in (['characteristics'], ['equilibrium', '--pad', 'soft'],\n"
            "             ['receptance', '--pad', 'medium', '--fmin', '10', '--fmax', '700', '--n', '5'],\n"
            "             ['frf', '--pad', 'stiff', '--fmin', '10', '--fmax', '700', '--n', '5'],\n"
            "             ['spectrum', '--pad', 'medium'], ['fit', '--pad', 'medium']):\n"
            "    assert main(argv + ['--json']) == 0, argv\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.parametrize("hidden,argv,extra", [
    ("matplotlib", ["figures", "--out", "unused"], "plots"),
    ("fmpy", ["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency", "100",
              "--duration", "0.01", "--step", "1e-5", "--out", "unused.csv"], "fmu"),
    ("matplotlib", ["compare", "--pad", "medium"], "plots"),
    ("pythonfmu", ["demo", "--out", "unused"], "fmu"),
    ("distributed", ["study", "--samples", "2", "--out", "unused.csv"], "study"),
])
def test_missing_extra_is_one_line_naming_it(capsys, monkeypatch, tmp_path, hidden, argv, extra):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, hidden, None)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.startswith("railtrack: error: ") and len(err.strip().splitlines()) == 1
    assert f"pip install 'railtrack[{extra}]'" in err and hidden in err
    assert list(tmp_path.iterdir()) == []  # refused before doing anything


def test_in_process_simulate_and_serial_study_need_no_fmpy_or_dask(capsys, monkeypatch,
                                                                   tmp_path):
    monkeypatch.setitem(sys.modules, "fmpy", None)
    out = tmp_path / "run.csv"
    code, _, err = run(capsys, "simulate", "--pad", "medium", "--roughness", "harmonic",
                       "--frequency", "100", "--duration", "0.002", "--step", "1e-5",
                       "--out", str(out), "--in-process", "--json")
    assert code == 0, err
    assert out.exists()


def test_late_missing_module_is_mapped_or_reraised():
    exc = ModuleNotFoundError("No module named 'matplotlib'", name="matplotlib")
    assert "railtrack[plots]" in missing_extra_message(exc)
    assert missing_extra_message(ModuleNotFoundError("x", name="nonexistent")) is None
    with pytest.raises(MissingExtraError, match=r"pip install 'railtrack\[fmu\]'"):
        sys.modules.setdefault("_railtrack_probe", None)
        EXTRA_OF["_railtrack_probe"] = "fmu"
        try:
            need("_railtrack_probe")
        finally:
            del EXTRA_OF["_railtrack_probe"], sys.modules["_railtrack_probe"]


# --- writing into an installed package ----------------------------------------------------

@pytest.fixture
def installed(monkeypatch):
    """Pretend the repository's data are an installed package's."""
    monkeypatch.setattr(resources, "SOURCE_TREE", False)
    monkeypatch.setattr(resources, "PACKAGE_DIR", REPO)


@pytest.mark.parametrize("argv,what", [
    (["calibrate", "--write"], "parameter set"),
    (["calibrate-causal", "--write"], "causal damping file"),
    (["fit", "--all", "--write"], "fit folder"),
])
def test_write_into_installed_package_is_refused(capsys, installed, argv, what):
    before = {p: p.read_bytes() for p in (REPO / "models").rglob("*") if p.is_file()}
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert what in err and "--params COPY/uic60_cfr.toml" in err
    assert len(err.strip().splitlines()) == 1
    assert {p: p.read_bytes() for p in (REPO / "models").rglob("*") if p.is_file()} == before


def test_write_beside_a_copy_passed_with_params(capsys, installed, tmp_path):
    shutil.copytree(REPO / "models", tmp_path / "models")
    params = tmp_path / "models" / "uic60_cfr.toml"
    (tmp_path / "models" / "fits" / "medium.json").unlink()
    code, _, err = run(capsys, "fit", "--pad", "medium", "--write", "--params", str(params),
                       "--json")
    assert code == 0, err
    new = json.loads((tmp_path / "models" / "fits" / "medium.json").read_text())
    old = json.loads((REPO / "models" / "fits" / "medium.json").read_text())
    assert new["parameter_digest"] == old["parameter_digest"] and new["order"] == old["order"]


# --- the wheel ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out),
                        str(REPO)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    (path,) = out.glob("railtrack-*.whl")
    return path


def test_wheel_carries_the_data_unchanged(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        for src in list((REPO / "models").rglob("*")) + list((REPO / "fmu_src").rglob("*")):
            if src.is_file() and "__pycache__" not in src.parts and src.suffix != ".tmp":
                arc = "railtrack/" + src.relative_to(REPO).as_posix()
                assert arc in names, arc
                assert z.read(arc) == src.read_bytes(), arc
        meta = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert f"Version: {railtrack.__version__}" in meta
    core = [ln for ln in meta.splitlines() if ln.startswith("Requires-Dist:") and "extra ==" not in ln]
    assert sorted(ln.split()[1].split(">")[0] for ln in core) == ["numpy", "scipy"]


def test_installed_wheel_works_outside_the_source_tree(wheel, tmp_path):
    target = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:  # a pure-Python wheel installs by unpacking
        z.extractall(target)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target), "XDG_CACHE_HOME": str(tmp_path / "cache")}
    probe = ("import railtrack, railtrack.resources as r; "
             "print(railtrack.__file__); print(r.SOURCE_TREE); print(r.DEFAULT_PARAMS)")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=work,
                       env=env)
    assert r.returncode == 0, r.stderr
    file, source_tree, default = r.stdout.split("\n")[:3]
    assert file.startswith(str(target)) and source_tree == "False"
    assert default == str(target / "railtrack" / "models" / "uic60_cfr.toml")
    cli = [sys.executable, "-m", "railtrack.cli"]
    r = subprocess.run(cli + ["receptance", "--pad", "medium", "--fmin", "100", "--fmax",
                              "100", "--n", "1", "--json"], capture_output=True, text=True,
                       cwd=work, env=env)
    assert r.returncode == 0, r.stderr
    here = subprocess.run(cli + ["receptance", "--pad", "medium", "--fmin", "100", "--fmax",
                                 "100", "--n", "1", "--json"], capture_output=True, text=True,
                          cwd=REPO)
    assert json.loads(r.stdout)["real"] == json.loads(here.stdout)["real"]
    r = subprocess.run(cli + ["fit", "--all", "--write"], capture_output=True, text=True,
                       cwd=work, env=env)
    assert r.returncode == 2 and "belongs to the installed package" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
