"""Statics: pad and ballast characteristics, the equivalent trilinear law, the
track parameter set, the beam and the static equilibrium (MODEL.md 1–3, 9)."""
# the public names of the former railtrack/track.py, so that
# `from railtrack.track import ...` keeps working
from .parameters import (  # noqa: F401
    PAD_NAMES,
    MODELS_DIR,
    DEFAULT_PARAMS,
    TrackParameters,
    TrackVariant,
    load_parameters,
    pad_position,
)
__all__ = [
    'PAD_NAMES',
    'MODELS_DIR',
    'DEFAULT_PARAMS',
    'TrackParameters',
    'TrackVariant',
    'load_parameters',
    'pad_position',
]
