"""A cached FMU built from other model sources than today's is rebuilt, not stepped.

The cached FMUs are found by what they were fitted from (parameter digest, bay digest,
layout); :func:`railtrack.fmu.sources.built_from_current_sources` adds the model's own
sources. Checked on FMUs built here: each kind built from today's ``fmu_src`` passes; the
same FMU against a copy of ``fmu_src`` with one byte of one carried file changed fails;
and the default native FMU of ``--fmu native`` whose ``sources/railtrack_model.c`` is not
today's is rebuilt by :func:`railtrack.timedomain.cosim.resolve_fmu`.
"""
import shutil
import zipfile

import pytest

pytest.importorskip("fmpy")

from railtrack.fmu.sources import built_from_current_sources  # noqa: E402
from railtrack.resources import FMU_SRC  # noqa: E402


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    from railtrack.fmu.bay import SHIM_NAME, build_bay_fmus
    from railtrack.fmu.build import build_fmus
    d = tmp_path_factory.mktemp("fmus")
    one = build_fmus(d / "one", None, kinds=("python", "native"))
    bay = build_bay_fmus(d / "bay", None, "euler-bernoulli", kinds=("native",))
    return {"python": (one["python"], ()), "native": (one["native"], ()),
            "bay": (bay["native"], (SHIM_NAME,))}


def _carried(path):
    with zipfile.ZipFile(path) as z:
        return [n.partition("/")[2] for n in z.namelist()
                if n.partition("/")[0] in ("sources", "resources")
                and (FMU_SRC / n.partition("/")[2]).is_file()]


@pytest.mark.parametrize("kind", ["python", "native", "bay"])
def test_current_sources_pass_and_one_changed_byte_fails(built, kind, tmp_path):
    path, generated = built[kind]
    assert built_from_current_sources(path, generated=generated)
    carried = [f for f in _carried(path) if f not in generated]
    assert carried, "the FMU carries none of fmu_src's files: nothing would be compared"
    src = tmp_path / "fmu_src"
    shutil.copytree(FMU_SRC, src)
    target = src / carried[0]
    target.write_bytes(target.read_bytes() + b" ")
    assert not built_from_current_sources(path, src, generated=generated)


def test_the_bay_shim_is_not_todays_header():
    """The reason ``generated`` exists: the bay FMU's railtrack_model.h is its own."""
    from railtrack.fmu.bay import SHIM, SHIM_NAME
    assert SHIM.encode() != (FMU_SRC / SHIM_NAME).read_bytes()


def _staled(path):
    """Rewrite the FMU at ``path`` with its first carried fmu_src file changed (an FMU of an
    older railtrack, as the cache may hold it)."""
    carried = _carried(path)
    old = path.read_bytes()
    tmp = path.with_suffix(".old")
    tmp.write_bytes(old)
    with zipfile.ZipFile(tmp) as z, zipfile.ZipFile(path, "w") as out:
        for info in z.infolist():
            data = z.read(info)
            if info.filename.partition("/")[2] == carried[0] and \
                    info.filename.partition("/")[0] in ("sources", "resources"):
                data = data + b"\n"
            out.writestr(info, data)
    tmp.unlink()


def _resolvers():
    """(name, resolve(params) -> path) of every cache that --fmu python|native fills."""
    from railtrack.fmu.bay import ensure_bay_fmu
    from railtrack.timedomain import cosim
    from railtrack.timedomain.cosim_wheels import resolve_bogie_fmu
    return {"python": lambda p: cosim.ensure_fmu(p, None),
            "native": lambda p: cosim.resolve_fmu(p, "native"),
            "bay-native": lambda p: ensure_bay_fmu(p, "euler-bernoulli", "native"),
            "bogie-native": lambda p: resolve_bogie_fmu(p, [0.0, -2.5], "native")}


@pytest.mark.parametrize("which", ["python", "native", "bay-native", "bogie-native"])
def test_a_stale_cached_fmu_is_rebuilt_and_a_current_one_reused(which, tmp_path, monkeypatch):
    """Each cache: built once; reused untouched while current (same bytes, same mtime);
    rebuilt once its carried sources are not today's (multi-port: it was refused before)."""
    from railtrack.fmu import build
    from railtrack.fmu.bay import SHIM_NAME
    from railtrack.timedomain import cosim
    from railtrack.track.parameters import load_parameters
    monkeypatch.setattr(cosim, "DEFAULT_OUT", tmp_path)
    monkeypatch.setattr(build, "DEFAULT_OUT", tmp_path)
    p = load_parameters()
    resolve = _resolvers()[which]
    generated = (SHIM_NAME,) if which.startswith("bay") else ()
    path = resolve(p)
    assert path.is_relative_to(tmp_path) and built_from_current_sources(path,
                                                                        generated=generated)
    stamp = path.stat().st_mtime_ns
    assert resolve(p) == path and path.stat().st_mtime_ns == stamp  # reused, not rebuilt
    _staled(path)
    assert not built_from_current_sources(path, generated=generated)
    assert resolve(p) == path and built_from_current_sources(path, generated=generated)
