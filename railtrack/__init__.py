"""railtrack: the track half of the wheel–rail vertical vibration problem.

Subpackages, lowest layer first (a module imports only its own layer or lower ones;
``tests/test_layout.py`` checks it):

- ``track``: pad and ballast characteristics, the equivalent trilinear law, the parameter
  set, the beam and the static equilibrium;
- ``frequency``: rail receptance (one and several wheels), FRFs, roughness, 1/3-octave
  spectra, the causal damping law, calibration;
- ``statespace``: state-space fits (SISO, MIMO), passivity, discretisation, the stored and
  load-grid fits, the load-scheduled model;
- ``fmu``: the FMU builders (PythonFMU, native C) and fast FMI calls;
- ``timedomain``: excitation, coupling step maps, the co-simulation harness, comparison;

then ``study``, ``plots`` and the ``cli`` on top, and the shared ``errors``, ``units``,
``outputs``, ``resources``, ``extras`` below everything. SI units; displacements and forces
positive downward; ``exp(+iωt)``. The equations and conventions are in ``docs/model.md`` of
the repository, numbered as the docstrings cite them. The core needs numpy and scipy only;
FMUs, plots and the Dask study are extras (``pip install 'railtrack[all]'``).
"""
from .errors import ConvergenceError, ParameterError, RailtrackError, StaleFitError
from .frequency.interaction import FRFs, track_frfs, wheel_rail_frfs
from .frequency.receptance import Receptance, rail_receptance, receptance
from .frequency.spectra import BandSpectra, band_spectra, third_octave_bands
from .statespace.siso import StateSpace, fit_receptance, passivity, zoh
from .track.characteristics import Bilinear, HertzBallast, MixedPad, PadCurve, fit_bilinear
from .track.equilibrium import Equilibrium, equilibrium_of, solve_equilibrium
from .track.equivalent import TrilinearLaw, applicability_limit
from .track.parameters import PAD_NAMES, TrackParameters, load_parameters

__version__ = "0.1.0"  # the one source of the version (pyproject.toml reads it)

__all__ = [
    "Bilinear", "HertzBallast", "MixedPad", "PadCurve", "fit_bilinear",
    "Equilibrium", "equilibrium_of", "solve_equilibrium",
    "TrilinearLaw", "applicability_limit",
    "ConvergenceError", "ParameterError", "RailtrackError", "StaleFitError",
    "FRFs", "track_frfs", "wheel_rail_frfs",
    "Receptance", "rail_receptance", "receptance",
    "BandSpectra", "band_spectra", "third_octave_bands",
    "StateSpace", "fit_receptance", "passivity", "zoh",
    "PAD_NAMES", "TrackParameters", "load_parameters",
]
