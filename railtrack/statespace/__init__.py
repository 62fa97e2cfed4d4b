"""State-space fits of the receptance: SISO and MIMO vector fitting, passivity,
discretisation, the stored fits, the load-grid fits and the load-scheduled
model (MODEL.md 8)."""
# the public names of the former railtrack/statespace.py, so that
# `from railtrack.statespace import ...` keeps working
from .siso import (  # noqa: F401
    StateSpace,
    vector_fit,
    fit_receptance,
    passivity,
    enforce_passivity,
    zoh,
    closed_loop_matrix,
)
__all__ = [
    'StateSpace',
    'vector_fit',
    'fit_receptance',
    'passivity',
    'enforce_passivity',
    'zoh',
    'closed_loop_matrix',
]
