"""The FMUs: the PythonFMU builder (``build``), the native C FMU generator (``native``) and
fast FMI 2.0 calls on an FMU that fmpy has loaded (``fmicall``)."""
# the public names of the former railtrack/fmu.py, so that
# `from railtrack.fmu import ...` keeps working
from .build import (  # noqa: F401
    FMU_NAME,
    FMU_SRC,
    SLAVE_SOURCE,
    DEFAULT_OUT,
    FMU_KINDS,
    build_fmu,
    compact_load_fits,
    served_range,
    build_fmus,
)
__all__ = [
    'FMU_NAME',
    'FMU_SRC',
    'SLAVE_SOURCE',
    'DEFAULT_OUT',
    'FMU_KINDS',
    'build_fmu',
    'compact_load_fits',
    'served_range',
    'build_fmus',
]
