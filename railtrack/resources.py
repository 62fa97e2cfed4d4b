"""Where railtrack's data live: the parameter sets (``models/``) and the FMU sources (``fmu_src/``).

The top-level ``models/`` and ``fmu_src/`` folders of the repository are the source of
truth. A wheel carries copies of them as the data sub-packages ``railtrack/models`` and
``railtrack/fmu_src`` (``pyproject.toml``: ``package-dir``). This module is the one place
that decides which copy is used:

* a source tree (a clone, or an editable install): the folders beside the package,
  recognised by ``pyproject.toml`` and ``models/`` next to the ``railtrack/`` folder;
* an installed package: the folders inside the package.

An installed package's data are read-only for railtrack: commands that rewrite a
parameter set (``calibrate --write``, ``calibrate-causal --write``, ``fit --write``)
refuse to write there (:func:`check_writable`) and ask for a copy passed with
``--params``. FMUs built on demand go to ``fmu_build/`` in a source tree and to the
user's cache folder otherwise.
"""
import os
from pathlib import Path

from .errors import ParameterError

__all__ = ["PACKAGE_DIR", "SOURCE_TREE", "DATA_ROOT", "MODELS_DIR", "FMU_SRC", "DEFAULT_PARAMS",
           "FMU_BUILD_DIR", "FIT_CACHE_DIR", "check_writable", "scratch_dir"]

PACKAGE_DIR = Path(__file__).resolve().parent
"""The ``railtrack/`` package folder."""

_REPO = PACKAGE_DIR.parent
SOURCE_TREE = (_REPO / "pyproject.toml").is_file() and (_REPO / "models").is_dir()
"""True when running from a source tree (clone or editable install)."""

DATA_ROOT = _REPO if SOURCE_TREE else PACKAGE_DIR
"""Folder that holds ``models/`` and ``fmu_src/``: the repository or the installed package."""

MODELS_DIR = DATA_ROOT / "models"
"""Parameter sets, causal damping laws and precomputed fits."""

DEFAULT_PARAMS = MODELS_DIR / "uic60_cfr.toml"
"""The default parameter set."""

FMU_SRC = DATA_ROOT / "fmu_src"
"""Sources packed into the FMUs (they import nothing of railtrack)."""


def _cache_dir(name="fmu_build"):
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "railtrack" / name


FMU_BUILD_DIR = _REPO / "fmu_build" if SOURCE_TREE else _cache_dir()
"""Default folder of FMUs built on demand: ``fmu_build/`` in a source tree, else
``$XDG_CACHE_HOME/railtrack/fmu_build`` (``~/.cache/railtrack/fmu_build``)."""

FIT_CACHE_DIR = FMU_BUILD_DIR / "fits" if SOURCE_TREE else _cache_dir("fits")
"""Fits of wheel layouts made on demand (:mod:`railtrack.statespace.fitcache`):
``fmu_build/fits/`` in a source tree, else ``$XDG_CACHE_HOME/railtrack/fits``."""


def scratch_dir(prefix, dir=None, keep=False):
    """A temporary folder ``<dir>/<prefix>pid<pid>_XXXXXXXX`` for a build or an unpacked
    FMU: a context manager that removes it on leaving, or with ``keep`` its path (the
    caller removes it). Folders of the same ``prefix`` whose process is gone (killed with
    kill -9, so never cleaned up) are removed first."""
    import shutil
    import tempfile
    root = Path(dir or tempfile.gettempdir())
    for old in root.glob(f"{prefix}pid*_*"):
        pid = old.name[len(prefix) + 3:].partition("_")[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            shutil.rmtree(old, ignore_errors=True)
    name = f"{prefix}pid{os.getpid()}_"
    if keep:
        return tempfile.mkdtemp(prefix=name, dir=dir)
    return tempfile.TemporaryDirectory(prefix=name, dir=dir)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process
        return True
    return True


def check_writable(path, what="parameter set"):
    """Refuse to write ``path`` when it lies inside an installed package's data.

    Raises :class:`ParameterError` telling to copy the parameter set and pass the copy
    with ``--params`` (the files are then written beside the copy). In a source tree
    ``models/`` is the source of truth and may be rewritten.
    """
    path = Path(path).resolve()
    if not SOURCE_TREE and path.is_relative_to(PACKAGE_DIR):
        raise ParameterError(
            f"the {what} {path} belongs to the installed package and is not rewritten; copy "
            f"the folder {MODELS_DIR} elsewhere and pass --params COPY/{DEFAULT_PARAMS.name} "
            "(files are written beside it)")
    return path
