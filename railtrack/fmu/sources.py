"""Whether a built FMU carries today's model sources.

A cached FMU is found by what it was fitted from (the parameter digest, the bay digest, the
wheel layout); that says nothing of the C model or the slave it was built with. Every FMU
railtrack builds carries copies of its ``fmu_src/`` files (native: ``sources/``, PythonFMU:
``resources/``), so a cached one built by an older railtrack is recognised by comparing
those copies with today's files, and rebuilt rather than stepped.
"""
import zipfile
from pathlib import Path

from ..resources import FMU_SRC

__all__ = ["built_from_current_sources"]

_CARRIERS = ("sources", "resources")


def built_from_current_sources(path, src_dir=FMU_SRC, generated=()):
    """True when every copy of a ``src_dir`` file that the FMU at ``path`` carries is
    byte-identical to the file in ``src_dir``; False for a stale copy or an unreadable
    archive. Files the FMU carries that ``src_dir`` has not (generated tables, PythonFMU's
    own package), and the names in ``generated`` (files the builder writes in place of
    ``src_dir``'s, e.g. the bay FMUs' ``railtrack_model.h`` shim), are not compared.

    >>> built_from_current_sources("no/such.fmu")
    False
    """
    src = Path(src_dir)
    try:
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                carrier, _, rel = info.filename.partition("/")
                if carrier not in _CARRIERS or not rel or info.is_dir() or rel in generated:
                    continue
                mine = src / rel
                if mine.is_file() and z.read(info) != mine.read_bytes():
                    return False
    except (OSError, zipfile.BadZipFile):
        return False
    return True
