"""Building the track FMUs from ``fmu_src/`` and the precomputed fits: ``RailTrack.fmu``
(PythonFMU) here, ``RailTrackNative.fmu`` / ``RailTrackNative3.fmu`` (C) through
:mod:`railtrack.fmu.native`; :func:`build_fmus` writes all three.

PythonFMU writes the archive; two repairs of its model description follow so that
``fmpy validate`` accepts it: ``ModelStructure/InitialUnknowns`` lists every output and
calculated parameter with ``initial="calculated"`` (PythonFMU leaves it empty), and the
Real variables carry their units (PythonFMU has no unit attribute), and ``static_load``
its served range (min/max) and ``load_filter_frequency`` its limits; the
``DefaultExperiment`` and ``documentation/index.html`` are the native FMUs' (one source:
:func:`~railtrack.fmu.native.default_experiment_xml`, :func:`~railtrack.fmu.native.documentation`).

PythonFMU's entry script is ``fmu_src/railtrack_fmu_entry.py``, not the slave itself: PythonFMU
re-executes its entry script on every instantiation (see that file).

A one-wheel FMU embeds, beside the fixed-load fits ``railtrack_fits/<pad>.json``, the
load-grid fits ``railtrack_load_fits/<pad>.json`` in a compact form (:func:`compact_load_fits`:
the grid models, the static curve and the blend origins; no fit records or dense check).
"""
import json
import shutil
import sys
import zipfile
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree import ElementTree as ET

from ..errors import RailtrackError
from ..extras import need
from ..statespace.fits import bogie_layout, load_bogie_fit, load_fit
from ..statespace.bogieloadfits import bogie_load_fits_path, read_bogie_load_fits
from ..statespace.loadfits import read_load_fits
from .native import (default_experiment_xml, documentation, port_parameter_vrs,
                     served_range)
from .pyexport import build_export_library, export_choice
from ..resources import FMU_BUILD_DIR, FMU_SRC, scratch_dir
from ..track.parameters import PAD_NAMES, load_parameters

__all__ = ["FMU_NAME", "FMU_SRC", "SLAVE_SOURCE", "DEFAULT_OUT", "FMU_KINDS", "build_fmu",
           "compact_load_fits", "served_range",
           "build_fmus"]

# fmu_src/ of the source tree, or its copy inside an installed package (resources.py)
SLAVE_SOURCE = FMU_SRC / "railtrack_fmu.py"
MODELS_SOURCE = FMU_SRC / "railtrack_fmu_models.py"
"""The slave's track models: it loads them from beside itself (in the FMU, ``resources/``)."""
ENTRY_SOURCE = FMU_SRC / "railtrack_fmu_entry.py"
"""PythonFMU's entry script: it hands over the class of :data:`SLAVE_SOURCE` (loaded once per
process: PythonFMU re-executes the entry script on every instantiation and keeps what it
defined)."""
DEFAULT_OUT = FMU_BUILD_DIR
FMU_NAME = "RailTrack.fmu"
WHEEL_LOADS = "wheel_loads.json"  # the slave's WHEEL_LOAD_VRS resource
FMU_KINDS = ("python", "native", "native3")
UNITS = {"contact_force": "N", "rail_displacement": "m", "rail_velocity": "m/s",
         "static_load": "N", "static_deflection": "m", "fit_band_low": "Hz",
         "fit_band_high": "Hz", "contact_force_rate": "N/s", "contact_force_rate2": "N/s2",
         "contact_force_rate3": "N/s3", "wheel_position": "m", "load_filter_frequency": "Hz"}
LOAD_FILTER_MAX = 20.0
"""Largest ``load_filter_frequency``, Hz (the slave models' ``FILTER_MAX``)."""
_GRID_KEYS = ("load", "A", "B", "C", "static_deflection", "static_compliance")
BASE_UNITS = {"N": {"kg": "1", "m": "1", "s": "-2"}, "m": {"m": "1"},
              "m/s": {"m": "1", "s": "-1"}, "Hz": {"s": "-1"},
              "N/s": {"kg": "1", "m": "1", "s": "-3"}, "N/s2": {"kg": "1", "m": "1", "s": "-4"},
              "N/s3": {"kg": "1", "m": "1", "s": "-5"}}


def _fix_model_description(xml_bytes, load_range=None):
    """The repaired model description; ``load_range`` ``(min, max)`` (N) of ``static_load``."""
    root = ET.fromstring(xml_bytes)
    limits = {"load_filter_frequency": (0.0, LOAD_FILTER_MAX)}
    if load_range is not None:
        limits["static_load"] = load_range
    units = ET.Element("UnitDefinitions")
    for name, base in BASE_UNITS.items():
        ET.SubElement(ET.SubElement(units, "Unit", name=name), "BaseUnit", base)
    # schema order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, ...
    root.insert(list(root).index(root.find("CoSimulation")) + 1, units)
    initial = []
    for i, sv in enumerate(root.find("ModelVariables"), start=1):
        real = sv.find("Real")
        stem = sv.get("name").partition("[")[0]  # port j of a multi-port FMU: "stem[j]"
        if real is not None and stem in UNITS:
            real.set("unit", UNITS[stem])
        if real is not None and stem in limits:
            lo, hi = limits[stem]
            if stem == "static_load" and "[" in sv.get("name"):  # static_load[j]: 0 = common
                lo = 0.0
            real.set("min", repr(float(lo)))
            real.set("max", repr(float(hi)))
        if sv.get("initial") == "calculated" or (sv.get("causality") == "output"
                                                  and sv.get("initial") is None):
            initial.append(i)
    # schema order: ..., LogCategories, DefaultExperiment, VendorAnnotations, ModelVariables
    for old in root.findall("DefaultExperiment"):
        root.remove(old)
    root.insert(list(root).index(root.find("ModelVariables")),
                ET.fromstring(default_experiment_xml()))
    structure = root.find("ModelStructure")
    for old in structure.findall("InitialUnknowns"):
        structure.remove(old)
    if initial:
        node = ET.SubElement(structure, "InitialUnknowns")
        for i in initial:
            ET.SubElement(node, "Unknown", index=str(i), dependencies="")
    return parseString(ET.tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8")


def default_out(positions=None):
    """Default output folder: :data:`DEFAULT_OUT`, for several wheels its subfolder
    ``bogie_<layout>`` (so that a multi-port build never replaces the single-wheel FMUs)."""
    if positions is None or len(positions) == 1:
        return DEFAULT_OUT
    return DEFAULT_OUT / f"bogie_{bogie_layout(positions)}"


def fit_documents(params, positions=None):
    """The fit documents an FMU embeds: one per pad (one wheel), or the stored MIMO fit of
    the wheels at ``positions`` (N >= 2; :func:`railtrack.statespace.fits.load_bogie_fit`)."""
    if positions is None or len(positions) == 1:
        return [load_fit(params, pad) for pad in PAD_NAMES]
    return [load_bogie_fit(params, positions)]


def load_fit_documents(params, positions=None):
    """The load-fits documents of the pads (``models/load_fits``, staleness checked) for a
    one-wheel FMU; for several wheels the layout's bogie load fits
    (``models/load_fits/bogie_<layout>.json``, every wheel at a common load) when stored,
    else None (the FMU serves the parameter set's load only, from the stored MIMO fit)."""
    if positions is not None and len(positions) > 1:
        if not bogie_load_fits_path(params, positions).exists():
            return None
        return [read_bogie_load_fits(params, positions)]
    return [read_load_fits(params, pad) for pad in PAD_NAMES]


def compact_load_fits(doc):
    """What the slave needs of a load-fits document (``railtrack.statespace.loadfits``): the range,
    the blend origins, per grid load the model and the static curve (drops the fit records
    and the dense check, about half the text)."""
    keep = ("pad", "load_min", "load_max", "static_load", "transition_loads", "origins",
            "blend", "static_curve", "band", "damping", "parameter_digest", "fit_digest",
            "parameter_set", "units")
    out = {k: doc[k] for k in keep + tuple(k for k in ("positions", "n_wheels") if k in doc)}
    out["grid"] = [{k: g[k] for k in _GRID_KEYS} for g in doc["grid"]]
    return out


def _check_builder(builder):
    """Refuse a PythonFMU builder without its prebuilt binaries (a copy of the package from
    an FMU's resources, imported by a slave that ran in this process), which would build an
    FMU without ``binaries/``."""
    here = Path(sys.modules[builder.__module__].__file__).parent
    binaries = here / "resources" / "binaries"
    if not any(f.suffix in (".so", ".dll", ".dylib") for f in binaries.rglob("*")):
        raise RailtrackError(f"building the FMU: the pythonfmu package in use ({here}) has no "
                             "prebuilt binaries (an FMU's runtime copy, imported when a "
                             "PythonFMU ran in this process before pythonfmu was); build in "
                             "a new process")


def build_fmu(out=DEFAULT_OUT, params_path=None, positions=None, export=None):
    """Build ``out/RailTrack.fmu``; returns its path.

    The fits are read (and checked for staleness) from the parameter set; the FMU is
    assembled in a temporary folder and moved into place only when complete. With
    ``positions`` of N >= 2 wheels (m) the FMU has N ports (``contact_force[j]``, ...;
    ``railtrack_fmu.port_variables``) and embeds the stored MIMO fit of that layout
    (``railtrack_fits/bogie.json``).

    ``export``: the library behind the FMI calls (:mod:`railtrack.fmu.pyexport`):
    ``"pythonfmu"`` (PythonFMU's prebuilt binaries) or ``"railtrack"`` (this project's
    layer, compiled here for Linux against the running interpreter; the Windows binary
    stays PythonFMU's); None: ``$RAILTRACK_FMU_EXPORT``, else the default.
    """
    export = export_choice(export)
    FmuBuilder = need("pythonfmu", "building the FMU").FmuBuilder
    _check_builder(FmuBuilder)

    params = load_parameters(params_path)
    docs = fit_documents(params, positions)
    # the load grids (any static load; several wheels: a common one, when stored)
    full_load_docs = load_fit_documents(params, positions)
    load_docs = [compact_load_fits(d) for d in full_load_docs or ()]
    load_range = served_range(load_docs) if load_docs else (params.load, params.load)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with scratch_dir("railtrack_fmu_") as tmp:
        tmp = Path(tmp)
        fits = tmp / "railtrack_fits"
        fits.mkdir()
        project_files = [fits, SLAVE_SOURCE, MODELS_SOURCE]
        source = ENTRY_SOURCE
        if len(docs) == 1:
            (fits / "bogie.json").write_text(json.dumps(docs[0]))
            # static_load[j], load_filter_frequency at the native FMUs' value references
            (fits / WHEEL_LOADS).write_text(json.dumps(
                {"value_references": port_parameter_vrs(docs, full_load_docs)}))
            if load_docs:  # the bogie's load grid beside its fit
                grids = tmp / "railtrack_load_fits"
                grids.mkdir()
                (grids / "bogie.json").write_text(json.dumps(load_docs[0],
                                                             separators=(",", ":")))
                project_files.append(grids)
            # PythonFMU instantiates the slave with the script's folder as resources:
            # beside the fit, the slave declares its N ports
            source = tmp / ENTRY_SOURCE.name
            shutil.copy2(ENTRY_SOURCE, source)
            # the entry script finds the slave (and the slave its models) beside itself when
            # PythonFMU's builder runs it
            for slave in (SLAVE_SOURCE, MODELS_SOURCE):
                shutil.copy2(slave, tmp / slave.name)
        else:
            for d in docs:
                (fits / f"{d['pad']}.json").write_text(json.dumps(d))
            grids = tmp / "railtrack_load_fits"
            grids.mkdir()
            for d in load_docs:
                (grids / f"{d['pad']}.json").write_text(json.dumps(d, separators=(",", ":")))
            project_files.append(grids)
        doc_dir = tmp / "documentation"
        doc_dir.mkdir()
        (doc_dir / "index.html").write_text(documentation(docs, full_load_docs, kind="python",
                                                          export=export), encoding="utf-8")
        raw = tmp / "raw" / FMU_NAME
        try:
            FmuBuilder.build_FMU(source, dest=raw, project_files=project_files,
                                 documentation_folder=doc_dir,
                                 needsExecutionTool="true",
                                 canHandleVariableCommunicationStepSize="true",
                                 canGetAndSetFMUstate="true", canSerializeFMUstate="true")
        except Exception as exc:  # PythonFMU reports build problems with plain exceptions
            raise RailtrackError(f"building the FMU failed: {exc}") from None
        final = tmp / FMU_NAME
        linux_binary = f"binaries/linux64/{Path(FMU_NAME).stem}.so"
        layer = (build_export_library(tmp / "layer.so").read_bytes()
                 if export == "railtrack" else None)
        with zipfile.ZipFile(raw) as src, zipfile.ZipFile(final, "w", zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                data = src.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = _fix_model_description(data, load_range)
                elif item.filename == linux_binary and layer is not None:
                    data = layer
                dst.writestr(item, data)
        target = out / FMU_NAME
        shutil.move(str(final), str(target.with_suffix(".fmu.tmp")))
        target.with_suffix(".fmu.tmp").replace(target)
    return target


def build_fmus(out=None, params_path=None, kinds=FMU_KINDS, positions=None, export=None,
               me_load_filter=False):
    """Build the FMUs of ``kinds`` into ``out``; returns ``{kind: path}``.

    ``python``: ``RailTrack.fmu`` (PythonFMU, FMI 2.0 co-simulation); ``native``:
    ``RailTrackNative.fmu`` (C, FMI 2.0 co-simulation + model exchange); ``native3``:
    ``RailTrackNative3.fmu`` (C, FMI 3.0 co-simulation + model exchange). All from the same
    fits (checked for staleness). ``positions`` (m) of N >= 2 wheels: multi-port FMUs
    from the stored MIMO fit of that layout (ports ``contact_force[j]``, ...).
    ``export`` selects the export layer of ``RailTrack.fmu`` (:func:`build_fmu`).
    ``me_load_filter`` (one wheel): the native FMUs' model exchange also runs the
    load-scheduled model (``load_filter_frequency`` > 0): every grid fit's states (about
    700) are continuous states, which the fixed-load model leaves at 0 (a host's
    integrator carries them: in fmpy's CVode 14 times the time of the default FMU's).
    """
    from .native import build_native

    unknown = [k for k in kinds if k not in FMU_KINDS]
    if unknown:
        raise RailtrackError(f"unknown FMU kind {unknown[0]!r}; allowed: {', '.join(FMU_KINDS)}")
    params = load_parameters(params_path)
    out = default_out(positions) if out is None else out
    docs = fit_documents(params, positions)
    built = {}
    for kind in sorted(kinds, key=lambda k: k == "python"):  # native first: fails fastest
        if kind == "python":
            built[kind] = build_fmu(out, params_path, positions, export)
        else:
            built[kind] = build_native(out, docs, FMU_SRC, "2.0" if kind == "native" else "3.0",
                                       load_fits=load_fit_documents(params, positions),
                                       me_scheduled=me_load_filter)
    return {k: built[k] for k in kinds}
