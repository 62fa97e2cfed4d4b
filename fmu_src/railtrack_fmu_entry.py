"""PythonFMU's entry script of RailTrack.fmu: it hands PythonFMU the slave class
``RailTrack`` of ``railtrack_fmu.py`` (beside this file in the FMU's resources) and defines
nothing of its own.

PythonFMU 0.7's ``fmi2Instantiate`` executes this script again on every instantiation, in a
fresh local namespace whose contents are never freed, and afterwards drops one reference to
this module's namespace that it never took. Two consequences, both handled here:

- the slave's classes defined in this script would leak with every instance (measured
  131 kB per instantiate/free cycle): ``railtrack_fmu`` is loaded once per process and per
  text of it and of ``railtrack_fmu_models.py`` (the models it loads from beside itself:
  two FMUs with different slave code in one process each keep their own), under a name of
  its own, so that nothing else in the process (a build, a test that imports the file) is
  mixed up with it;
- the namespace would be freed while in use after a few instantiations (a crash) once
  nothing else holds it: each such execution adds the reference that PythonFMU drops.
"""
import ctypes
import hashlib
import importlib.machinery
import importlib.util
import os
import sys

MODELS = "railtrack_fmu_models.py"  # beside the slave, which loads it (its MODELS_FILE)

if locals() is not globals():  # executed by PythonFMU's class search, not imported
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))


def _slave_class():
    # PythonFMU has put this FMU's resources folder first on sys.path
    spec = importlib.machinery.PathFinder.find_spec("railtrack_fmu", sys.path)
    digest = hashlib.sha256()
    for path in (spec.origin, os.path.join(os.path.dirname(spec.origin), MODELS)):
        with open(path, "rb") as f:
            digest.update(f.read())
    key = "railtrack_fmu_" + digest.hexdigest()[:16]
    module = sys.modules.get(key)
    if module is None:
        spec = importlib.util.spec_from_file_location(key, spec.origin)
        module = sys.modules[key] = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[key]
            raise
    return module.RailTrack


# PythonFMU takes the Fmi2Slave subclass bound in this script's namespace
RailTrack = _slave_class()
