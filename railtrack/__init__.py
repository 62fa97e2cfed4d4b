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
import importlib

# The API below is imported on first use (PEP 562): `import railtrack.cli` then costs numpy
# alone, not scipy and every layer (1.6 s), so that a Ctrl-C in a command's first moments
# meets the command's own handler ("railtrack: interrupted") instead of a traceback from
# the imports. name -> module below railtrack.
_API = {
    **dict.fromkeys(("ConvergenceError", "ParameterError", "RailtrackError", "StaleFitError"),
                    "errors"),
    **dict.fromkeys(("FRFs", "track_frfs", "wheel_rail_frfs"), "frequency.interaction"),
    **dict.fromkeys(("Receptance", "rail_receptance", "receptance"), "frequency.receptance"),
    **dict.fromkeys(("BandSpectra", "band_spectra", "third_octave_bands"), "frequency.spectra"),
    **dict.fromkeys(("StateSpace", "fit_receptance", "passivity", "zoh"), "statespace.siso"),
    **dict.fromkeys(("Bilinear", "HertzBallast", "MixedPad", "PadCurve", "fit_bilinear"),
                    "track.characteristics"),
    **dict.fromkeys(("Equilibrium", "equilibrium_of", "solve_equilibrium"), "track.equilibrium"),
    **dict.fromkeys(("TrilinearLaw", "applicability_limit"), "track.equivalent"),
    **dict.fromkeys(("PAD_NAMES", "TrackParameters", "load_parameters"), "track.parameters"),
    **dict.fromkeys(("DiscreteEquilibrium", "discrete_equilibrium"),
                    "track.discrete_equilibrium"),
    **dict.fromkeys(("DiscreteReceptance", "discrete_receptance", "discrete_receptance_matrix",
                     "pinned_pinned_frequency"), "frequency.discrete"),
    **dict.fromkeys(("DecayRate", "track_decay_rate"), "frequency.decay"),
    **dict.fromkeys(("MovingStaticLoad", "moving_static_load"), "frequency.moving_load"),
}


def __getattr__(name):
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'railtrack' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_API))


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
    "DiscreteEquilibrium", "discrete_equilibrium",
    "DiscreteReceptance", "discrete_receptance", "discrete_receptance_matrix",
    "pinned_pinned_frequency", "DecayRate", "track_decay_rate",
    "MovingStaticLoad", "moving_static_load",
]
