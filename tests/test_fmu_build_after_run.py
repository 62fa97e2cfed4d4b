"""A PythonFMU run in the process before ``build_fmu``: the slave imports ``pythonfmu``,
and where the process had not imported it yet it took the copy in the FMU's resources (a
folder removed when the FMU closes), from which a later build made an FMU without
``binaries/`` (seen as 'Cannot find shared library' when the suite ran
test_compare_wheels_profile before test_load_profile).

Second method: the built archive's listing, in a fresh interpreter that runs an FMU first.
"""
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from railtrack.errors import RailtrackError
from railtrack.fmu.build import _check_builder, build_fmu

ROOT = Path(__file__).resolve().parents[1]


def test_a_build_after_a_pythonfmu_ran_has_its_binaries(tmp_path):
    """A fresh interpreter opens and steps a PythonFMU (nothing imported pythonfmu before),
    closes it, then builds one: the new archive carries the Linux and Windows binaries."""
    first = build_fmu(tmp_path / "first")
    script = f"""
import zipfile
from railtrack.timedomain.tracks import TrackFMU
t = TrackFMU({str(first)!r}, "medium")
t.step(0.0, 1e-4, t.static_load)
t.close()
from railtrack.fmu.build import build_fmu
p = build_fmu({str(tmp_path / "second")!r})
print(sorted(n for n in zipfile.ZipFile(p).namelist() if n.startswith("binaries/")))
"""
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         cwd=tmp_path, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
                         timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    names = eval(res.stdout.strip().splitlines()[-1])
    assert "binaries/linux64/RailTrack.so" in names and "binaries/win64/RailTrack.dll" in names
    assert names == sorted(n for n in zipfile.ZipFile(first).namelist()
                           if n.startswith("binaries/"))


def test_a_builder_without_binaries_is_refused(tmp_path, monkeypatch):
    """A pythonfmu copy without its prebuilt binaries (an FMU's runtime copy) is refused
    naming the folder, instead of building an FMU without ``binaries/``."""
    pkg = tmp_path / "pythonfmu"
    (pkg / "resources").mkdir(parents=True)
    (pkg / "builder.py").write_text("class FmuBuilder:\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib.util
    spec = importlib.util.spec_from_file_location("fake_pythonfmu_builder", pkg / "builder.py")
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "fake_pythonfmu_builder", module)
    spec.loader.exec_module(module)
    with pytest.raises(RailtrackError, match="has no prebuilt binaries"):
        _check_builder(module.FmuBuilder)


def test_ctrl_c_inside_that_import_is_the_users_interrupt(tmp_path, monkeypatch):
    """Ctrl-C while ``pythonfmu`` is being imported surfaces as an ImportError from the
    KeyboardInterrupt: it propagates (``railtrack.cli.main`` reports it as an interrupt),
    never swallowed as 'pythonfmu not installed' (a SIGINT 0.2 s into a loaded ``simulate``
    was lost that way), and the unpacked FMU is removed."""
    import importlib.abc
    import importlib.util

    from railtrack.timedomain.tracks import TrackFMU
    fmu = build_fmu(tmp_path / "fmu")

    class Interrupted(importlib.abc.MetaPathFinder, importlib.abc.Loader):
        """pythonfmu is found; running its module code is interrupted (a C extension's
        import under Ctrl-C)."""

        def find_spec(self, name, path=None, target=None):
            if name == "pythonfmu":
                return importlib.util.spec_from_loader(name, self)
            return None

        def create_module(self, spec):
            return None

        def exec_module(self, module):
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as ki:
                raise ImportError("interrupted while importing pythonfmu") from ki

    for name in [m for m in sys.modules if m == "pythonfmu" or m.startswith("pythonfmu.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setattr(sys, "meta_path", [Interrupted(), *sys.meta_path])
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    with pytest.raises(ImportError) as info:
        TrackFMU(fmu, "medium")
    assert isinstance(info.value.__cause__, KeyboardInterrupt)
    assert not list((tmp_path / "tmp").glob("railtrack_fmu_*"))
