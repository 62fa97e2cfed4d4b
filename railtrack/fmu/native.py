"""The native (C) track FMUs: ``RailTrackNative.fmu`` (FMI 2.0) and ``RailTrackNative3.fmu``
(FMI 3.0), each co-simulation and model exchange in one archive.

The C model lives in ``fmu_src/`` (:data:`MODEL_SOURCES`: ``railtrack_model.c``,
``railtrack_step.c``, ``railtrack_vars.c``, and one interface file per FMI version). The fit numbers are not in it: :func:`railtrack.fmu.ctables.fit_header` writes them into
``railtrack_fits.h`` at build time (17 significant digits, so the C doubles are the JSON
doubles): for one wheel every grid fit of ``models/load_fits`` (the FMU serves any
``static_load`` of the range by the blend of two neighbours, and the load-scheduled model
with ``load_filter_frequency`` > 0), for several wheels the stored MIMO fit (its load only). The model descriptions are written here from the same
documents; the archive carries ``sources/`` that rebuild the binary (FMI 2.0 ``SourceFiles``,
FMI 3.0 ``buildDescription.xml``) and ``binaries/`` for Linux (always) and Windows (when
``x86_64-w64-mingw32-gcc`` is on the PATH).
"""
import hashlib
import json
import os
import shutil
import subprocess
import sys
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import escape

from ..errors import RailtrackError
from ..resources import scratch_dir
from .ctables import (  # noqa: F401  (modal_blocks, pad_sets, ...: public here as before)
    FILTER_MAX, fit_header, legacy_states, me_states, modal_blocks, n_ports, pad_sets,
    served_range, state_counts, state_value_references)

__all__ = ["NATIVE2_NAME", "NATIVE3_NAME", "modal_blocks", "fit_header", "build_native",
           "model_description", "MODEL_SOURCES", "C_SOURCES", "CFLAGS", "pad_sets",
           "state_counts", "served_range", "documentation", "default_experiment_xml"]

NATIVE2_NAME = "RailTrackNative"
NATIVE3_NAME = "RailTrackNative3"
MODEL_SOURCES = ("railtrack_model.c", "railtrack_step.c", "railtrack_vars.c")
C_SOURCES = {"2.0": MODEL_SOURCES + ("railtrack_fmi2.c",),
             "3.0": MODEL_SOURCES + ("railtrack_fmi3.c",)}
HEADERS = ("railtrack_model.h", "railtrack_internal.h", "railtrack_phi.h")
FMI_HEADERS = {"2.0": ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               "3.0": ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden")
MINGW = "x86_64-w64-mingw32-gcc"
PLATFORMS = {"2.0": ("linux64", "win64"), "3.0": ("x86_64-linux", "x86_64-windows")}
STEP_SIZE = 1e-4     # DefaultExperiment: the co-simulation step the harness uses
STOP_TIME = 0.1

VARIABLES = (
    # vr, name, type, causality, variability, unit, description
    (0, "contact_force", "Real", "input", "continuous", "N",
     "total compressive wheel-rail contact force [N]; not set before initialisation: "
     "static_load (at rest in equilibrium)"),
    (1, "rail_displacement", "Real", "output", "continuous", "m",
     "total rail displacement at the contact, static + dynamic, positive downward [m]"),
    (2, "rail_velocity", "Real", "output", "continuous", "m/s",
     "rail velocity at the contact, positive downward [m/s]"),
    (3, "pad", "String", "parameter", "fixed", None,
     "rail-pad characteristic: soft, medium or stiff"),
    (4, "static_load", "Real", "parameter", "fixed", "N",
     "static wheel load [N], any value in [min, max] before initialisation: the track starts "
     "at rest in equilibrium under it"),
    (5, "static_deflection", "Real", "calculatedParameter", "fixed", "m",
     "static rail deflection under static_load [m]"),
    (6, "fit_band_low", "Real", "calculatedParameter", "fixed", "Hz",
     "lower end of the fitted band [Hz]"),
    (7, "fit_band_high", "Real", "calculatedParameter", "fixed", "Hz",
     "upper end of the fitted band [Hz]"),
    (8, "fit_order", "Integer", "calculatedParameter", "fixed", None,
     "order of the state-space fit"),
    (9, "damping_law", "String", "calculatedParameter", "fixed", None,
     "damping law of the fitted track"),
    (10, "contact_force_rate", "Real", "input", "continuous", "N/s",
     "first time derivative of contact_force over the step (co-simulation; 0: zero-order "
     "hold) [N/s]"),
    (11, "contact_force_rate2", "Real", "input", "continuous", "N/s2",
     "second time derivative of contact_force over the step (co-simulation) [N/s2]"),
    (12, "contact_force_rate3", "Real", "input", "continuous", "N/s3",
     "third time derivative of contact_force over the step (co-simulation) [N/s3]"),
)
FILTER_ROW = (13, "load_filter_frequency", "Real", "parameter", "fixed", "Hz",
              "corner frequency of the load filter [Hz]: 0 the fixed-load model at static_load; "
              "> 0 load-scheduled co-simulation (model exchange: 0 only)")
WHEEL_LOAD_TEXT = ("static load of this wheel [N], set before initialisation; 0 (start): the "
                   "common static_load; the wheels' loads within +-25 % of their mean (the "
                   "dynamics of the common load at the mean, per-wheel static deflections)")
VR_TIME = 14  # one wheel; several: after the port variables (port_variables)
VR_STATE0 = 15
PORT_FLOWS = ((0, "contact_force"), (1, "rail_displacement"), (2, "rail_velocity"),
              (10, "contact_force_rate"), (11, "contact_force_rate2"),
              (12, "contact_force_rate3"))


def port_variables(N):
    """The variable table ``(vr, name, type, causality, variability, unit, description)``
    of an N-port FMU, the same names and value references as the PythonFMU's
    (``fmu_src/railtrack_fmu.py``, ``port_variables``): N = 1 is :data:`VARIABLES`; N >= 2
    renames port 1's flow variables ``stem[1]`` and adds ``wheel_position[j]`` (13 ..),
    ``static_deflection[j]``, then the six flow variables of ports 2..N; N = 1 adds
    ``load_filter_frequency`` (13). Returns
    ``(rows, vr_time)``: the FMI 3.0 time and the states follow the port variables."""
    if N == 1:
        return list(VARIABLES) + [FILTER_ROW], VR_TIME
    flows = dict(PORT_FLOWS)
    rows = [(vr, f"{n}[1]" if vr in flows else n, *rest) for vr, n, *rest in VARIABLES]
    vr = 13
    for stem, unit, text in (("wheel_position", "m", "position of the wheel along the rail, "
                              "wheel 1 at 0, the train runs towards +x [m]"),
                             ("static_deflection", "m", "static rail deflection at the wheel "
                              "under every wheel's static_load [m]")):
        for j in range(1, N + 1):
            rows.append((vr, f"{stem}[{j}]", "Real", "calculatedParameter", "fixed", unit,
                         f"wheel {j}: {text}"))
            vr += 1
    first = {r[0]: r for r in VARIABLES}
    for j in range(2, N + 1):
        for v0, stem in PORT_FLOWS:
            _, _, typ, caus, var, unit, text = first[v0]
            rows.append((vr, f"{stem}[{j}]", typ, caus, var, unit, f"wheel {j}: {text}"))
            vr += 1
    return rows, vr
UNITS = {"N": {"kg": 1, "m": 1, "s": -2}, "m": {"m": 1}, "m/s": {"m": 1, "s": -1},
         "Hz": {"s": -1}, "N/s": {"kg": 1, "m": 1, "s": -3}, "N/s2": {"kg": 1, "m": 1, "s": -4},
         "N/s3": {"kg": 1, "m": 1, "s": -5}, "s": {"s": 1}}


# ---- model descriptions ------------------------------------------------------------------

def _units_xml(version):
    out = ["  <UnitDefinitions>"]
    for name, base in UNITS.items():
        attrs = " ".join(f'{k}="{v}"' for k, v in base.items())
        out.append(f'    <Unit name="{name}"><BaseUnit {attrs}/></Unit>')
    out.append("  </UnitDefinitions>")
    return out


def _log_categories():
    return ["  <LogCategories>",
            '    <Category name="logStatusError" description="errors and refused calls"/>',
            '    <Category name="logStatusDiscard" description="refused steps"/>',
            '    <Category name="logStatusWarning" description="the scheduled load left the '
            'served range (once)"/>',
            "  </LogCategories>"]


def _start(name, sets):
    medium = next((s for s in sets if s["pad"] == "medium"), sets[0])
    name = name.partition("[")[0]  # port j of a multi-port FMU
    return {"contact_force": medium["nominal"], "static_load": medium["nominal"],
            "pad": medium["pad"], "contact_force_rate": 0.0, "contact_force_rate2": 0.0,
            "contact_force_rate3": 0.0, "load_filter_frequency": 0.0}.get(name)


def description_head(version, ident, guid, desc, source_files,
                     tool="railtrack build-fmu"):
    """The opening lines of a native FMU's ``modelDescription.xml`` (FMI ``version`` "2.0"
    or "3.0"): the XML declaration, ``fmiModelDescription`` (model ``ident``, ``guid`` or
    instantiation token, ``desc``, generation ``tool``) and the model-exchange and
    co-simulation elements (FMI 2.0 listing ``source_files``), the unit definitions, the log
    categories and the default experiment: everything before the model variables."""
    head = ['<?xml version="1.0" encoding="UTF-8"?>']
    if version == "2.0":
        files = "".join(f'<File name="{f}"/>' for f in source_files)
        head += [f'<fmiModelDescription fmiVersion="2.0" modelName="{ident}" guid="{guid}" '
                 f'description="{escape(desc)}" author="railtrack" version="0.1.0" '
                 f'license="MIT" generationTool="{tool}" '
                 f'variableNamingConvention="flat" numberOfEventIndicators="0">',
                 f'  <ModelExchange modelIdentifier="{ident}" canGetAndSetFMUstate="true" '
                 f'canSerializeFMUstate="true" completedIntegratorStepNotNeeded="true">',
                 f"    <SourceFiles>{files}</SourceFiles>", "  </ModelExchange>",
                 f'  <CoSimulation modelIdentifier="{ident}" '
                 f'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true" '
                 f'maxOutputDerivativeOrder="0" canGetAndSetFMUstate="true" '
                 f'canSerializeFMUstate="true">',
                 f"    <SourceFiles>{files}</SourceFiles>", "  </CoSimulation>"]
    else:
        head += [f'<fmiModelDescription fmiVersion="3.0" modelName="{ident}" '
                 f'instantiationToken="{guid}" description="{escape(desc)}" author="railtrack" '
                 f'version="0.1.0" license="MIT" generationTool="{tool}" '
                 f'variableNamingConvention="flat">',
                 f'  <ModelExchange modelIdentifier="{ident}" canGetAndSetFMUState="true" '
                 f'canSerializeFMUState="true" completedIntegratorStepNotNeeded="true"/>',
                 f'  <CoSimulation modelIdentifier="{ident}" '
                 f'canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" '
                 f'canSerializeFMUState="true" hasEventMode="false"/>']
    return head + _units_xml(version) + _log_categories() + ["  " + default_experiment_xml()]


def port_parameter_vrs(docs, load_fits=None):
    """Value references of the parameters a multi-port FMU (every kind) adds after the
    native FMUs' model-exchange states and derivatives, so that no earlier reference moves:
    ``{"static_load[j]": vr, ..., "load_filter_frequency": vr}`` (``RT_VR_WHEEL_LOAD``,
    ``RT_VR_PORT_FILTER``). ``docs``, ``load_fits``: as :func:`model_description`."""
    sets = pad_sets(docs, load_fits)
    N = n_ports([d for st in sets for d in st["fits"]])
    start = port_variables(N)[1] + 1 + 2 * state_counts(sets)[0]
    return {**{f"static_load[{j + 1}]": start + j for j in range(N)},
            "load_filter_frequency": start + N}


def model_description(version, docs, guid, source_files, load_fits=None, me_scheduled=False):
    """``modelDescription.xml`` text of the native FMU, FMI ``version`` "2.0" or "3.0"
    (``load_fits``, ``me_scheduled``: as :func:`fit_header`)."""
    sets = pad_sets(docs, load_fits)
    nx0 = legacy_states(docs, sets)
    docs = [d for st in sets for d in st["fits"]]
    nx, nxf = me_states(sets, n_ports(docs), me_scheduled)
    lo, hi = served_range(sets)
    ident = NATIVE2_NAME if version == "2.0" else NATIVE3_NAME
    desc = ("Track under one wheel (native C): UIC 60 rail on a nonhomogeneous two-layer "
            "foundation (rail pad, sleeper mass, ballast), linearised about the static wheel "
            "load; causal-damping state-space fit of the rail receptance, stepped exactly. "
            "Valid 6-700 Hz, vertical, one wheel.")
    if n_ports(docs) == 1 and lo < hi:
        desc += (f" Any static_load from {lo:g} to {hi:g} N: the positive blend of the fits "
                 "at the two neighbouring grid loads; load_filter_frequency > 0: "
                 "load-scheduled co-simulation (the static curve under slow load changes)"
                 + (" and model exchange." if me_scheduled else "."))
    elif lo < hi:
        desc += (f" {n_ports(docs)} wheels: any static_load from {lo:g} to {hi:g} N, every "
                 "wheel at it: the positive blend of the MIMO fits at the two neighbouring "
                 "grid loads; load_filter_frequency > 0: each wheel follows its own load "
                 "(co-simulation).")
    else:
        desc += f" static_load {lo:g} N only (min = max)."
    digest = docs[0].get("parameter_digest")
    if digest:  # what the harness checks an unpacked FMU against (railtrack.timedomain.cosim)
        desc += f" Built for the parameter set of parameter_digest {digest}."
    head = description_head(version, ident, guid, desc, source_files)
    # (vr, xml) in model-variable order; FMI 2.0 indices are the 1-based positions
    rows = []
    N = n_ports(docs)
    table, vr_time = port_variables(N)
    vr_state0 = vr_time + 1
    for vr, name, typ, caus, var, unit, text in table:
        attrs = {}
        initial = "calculated" if caus in ("output", "calculatedParameter") else None
        start = _start(name, sets)
        if unit:
            attrs["unit"] = unit
        if name == "static_load":
            attrs["min"], attrs["max"] = repr(lo), repr(hi)
        if name == "load_filter_frequency":
            attrs["min"], attrs["max"] = "0.0", repr(FILTER_MAX)
            if nxf:
                text = text.replace("co-simulation (model exchange: 0 only)",
                                    "co-simulation and model exchange")
        if version == "3.0" and name.startswith("contact_force_rate"):
            stem, sep, port = name.partition("[")
            lower = {"contact_force_rate": "contact_force", "contact_force_rate2":
                     "contact_force_rate", "contact_force_rate3": "contact_force_rate2"}[stem]
            attrs["derivative"] = str(next(r[0] for r in table if r[1] == lower + sep + port))
        rows.append((vr, name, typ, caus, var, initial, start, attrs, text))
    state_vrs, der_vrs = state_value_references(vr_state0, nx, nx0)
    names = [f"modal_state[{i + 1}]" for i in range(nx - nxf)] + [
        "filtered_load", "filtered_load_rate"][:nxf]
    texts = [f"modal state {i + 1} of the fit (model exchange: the states of the lower grid "
             "neighbour, then of the upper; 0 beyond the blend's order"
             + ("; load_filter_frequency > 0: every grid fit's, increasing load)" if nxf else
                ")") for i in range(nx - nxf)] + [
        "load_filter_frequency > 0: the contact force through the critically damped load "
        "filter [N] (else unused)", "its rate [N/s]"][:nxf]
    states = [(state_vrs[i], names[i], "Real", "local", "continuous", "exact", 0.0, {},
               texts[i]) for i in range(nx)]
    ders = [(der_vrs[i], f"der({names[i]})", "Real", "local", "continuous",
             "calculated", None, {"derivative": state_vrs[i]},
             f"derivative of modal state {i + 1}" if i < nx - nxf else
             f"derivative of {names[i]}") for i in range(nx)]
    rows += states[:nx0] + ders[:nx0] + states[nx0:] + ders[nx0:]
    if N > 1:  # per-wheel loads after the states (RT_VR_WHEEL_LOAD): earlier references kept
        added = port_parameter_vrs(docs, load_fits)
        rows += [(added[f"static_load[{j + 1}]"], f"static_load[{j + 1}]", "Real", "parameter",
                  "fixed", None, 0.0, {"unit": "N", "min": "0.0", "max": repr(hi)},
                  f"wheel {j + 1}: {WHEEL_LOAD_TEXT}") for j in range(N)]
        rows.append((added["load_filter_frequency"], "load_filter_frequency", "Real",
                     "parameter", "fixed", None, 0.0,
                     {"unit": "Hz", "min": "0.0", "max": repr(FILTER_MAX)},
                     "corner frequency of the load filter [Hz]: 0, the model at the static "
                     "loads; > 0 (co-simulation; model exchange: 0 only), each wheel follows "
                     "its own filtered force"))
    index = {r[0]: k + 1 for k, r in enumerate(rows)}
    if version == "3.0":
        rows.insert(0, (vr_time, "time", "Float64", "independent", "continuous", None, None, {},
                        "simulation time [s]"))
    body = ["  <ModelVariables>"]
    for vr, name, typ, caus, var, initial, start, attrs, text in rows:
        attrs = dict(attrs)
        if "derivative" in attrs and isinstance(attrs["derivative"], int):  # a modal state's
            state_vr = attrs["derivative"]
            attrs["derivative"] = str(index[state_vr] if version == "2.0" else state_vr)
        common = (f'name="{escape(name)}" valueReference="{vr}" description="{escape(text)}" '
                  f'causality="{caus}" variability="{var}"')
        if initial:
            common += f' initial="{initial}"'
        if version == "2.0":
            tattrs = dict(attrs)
            if start is not None:
                tattrs["start"] = start if typ == "String" else repr(float(start))
            if typ == "Real" and "unit" in tattrs:
                pass
            inner = " ".join(f'{k}="{escape(str(v))}"' for k, v in tattrs.items())
            body.append(f"    <ScalarVariable {common}><{typ} {inner}/></ScalarVariable>")
        else:
            t3 = {"Real": "Float64", "Integer": "Int32"}.get(typ, typ)
            if start is not None and typ != "String":
                attrs["start"] = repr(float(start))
            inner = " ".join(f'{k}="{escape(str(v))}"' for k, v in attrs.items())
            if typ == "String" and start is not None:
                body.append(f'    <String {common}><Start value="{escape(start)}"/></String>')
            else:
                body.append(f"    <{t3} {common} {inner}/>".replace("  />", " />"))
    body.append("  </ModelVariables>")
    by_name = {r[1]: r[0] for r in table}
    sfx = [""] if N == 1 else [f"[{j}]" for j in range(1, N + 1)]
    disp_vrs = [by_name["rail_displacement" + s] for s in sfx]
    vel_vrs = [by_name["rail_velocity" + s] for s in sfx]
    force_vrs = [by_name["contact_force" + s] for s in sfx]
    out_vrs = sorted(disp_vrs + vel_vrs)
    calc_vrs = [r[0] for r in table if r[3] == "calculatedParameter"]
    ms = ["  <ModelStructure>"]
    if version == "2.0":
        st = " ".join(str(index[v]) for v in state_vrs)
        forces = " ".join(str(index[v]) for v in force_vrs)
        deps = {**{v: st for v in disp_vrs}, **{v: f"{forces} {st}" for v in vel_vrs}}
        ms += ["    <Outputs>"]
        ms += [f'      <Unknown index="{index[v]}" dependencies="{deps[v]}"/>'
               for v in sorted(deps, key=lambda v: index[v])]
        ms += ["    </Outputs>", "    <Derivatives>"]
        ms += [f'      <Unknown index="{index[v]}"/>' for v in der_vrs]
        ms += ["    </Derivatives>", "    <InitialUnknowns>"]
        ms += [f'      <Unknown index="{i}"/>'
               for i in sorted(index[v] for v in out_vrs + calc_vrs + der_vrs)]
        ms += ["    </InitialUnknowns>"]
    else:
        st = " ".join(str(v) for v in state_vrs)
        forces = " ".join(map(str, force_vrs))
        ms += [f'    <Output valueReference="{v}" dependencies="{st}"/>' if v in disp_vrs else
               f'    <Output valueReference="{v}" dependencies="{forces} {st}"/>'
               for v in out_vrs]
        ms += [f'    <ContinuousStateDerivative valueReference="{v}"/>' for v in der_vrs]
        ms += [f'    <InitialUnknown valueReference="{v}"/>'
               for v in out_vrs + calc_vrs + der_vrs]
    ms.append("  </ModelStructure>")
    return "\n".join(head + body + ms + ["</fmiModelDescription>", ""])


def build_description(source_files, ident=NATIVE3_NAME):
    """FMI 3.0 ``sources/buildDescription.xml`` of the model ``ident``."""
    files = "\n".join(f'      <SourceFile name="{f}"/>' for f in source_files)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{ident}">\n'
            '    <SourceFileSet language="C99">\n'
            f"{files}\n    </SourceFileSet>\n"
            '    <Library name="m"/>\n'
            "  </BuildConfiguration>\n</fmiBuildDescription>\n")


def documentation(docs, load_fits=None, version="2.0", kind="native", export="pythonfmu",
                  me_scheduled=False):
    """``documentation/index.html`` of a track FMU: what it models, how it steps, the loads
    it serves and its variables; ``kind`` ``"native"`` (C, co-simulation and model
    exchange, FMI ``version``) or ``"python"`` (the PythonFMU slave, FMI 2.0
    co-simulation, behind the export layer ``export``: ``"pythonfmu"`` or ``"railtrack"``,
    :mod:`railtrack.fmu.pyexport`)."""
    sets = pad_sets(docs, load_fits)
    lo, hi = served_range(sets)
    docs = [d for st in sets for d in st["fits"]]
    rows = "".join(f"<tr><td>{vr}</td><td>{n}</td><td>{c}</td><td>{u or ''}</td>"
                   f"<td>{escape(t)}</td></tr>"
                   for vr, n, _, c, _, u, t in port_variables(n_ports(docs))[0])
    pads = ", ".join(sorted({d["pad"] for d in docs}))
    loads = f"{lo:g}" if lo == hi else f"{lo:g} to {hi:g}"
    wheels = ("<p>Per-wheel loads: static_load[j] (value references after the native "
              "FMUs' model-exchange states), 0 = the common static_load, within +-25 % "
              "of their mean: the dynamics of the common load at the mean, each port "
              "linearised about its own load, static_deflection[j] per wheel.</p>"
              if n_ports(docs) > 1 and lo < hi else "")
    if kind == "python":
        title = "RailTrack FMU (PythonFMU slave), FMI 2.0: co-simulation"
        via, rates = "", "all rates 0 is a zero-order hold."
        scheduled = "co-simulation, the rate inputs as above"
        pythonfmu = ("a host that is not Python itself must preload libpython (e.g. "
                     "LD_PRELOAD on Linux). Where that is not possible, or where the FMU is "
                     "extracted to a path with characters that a file URI percent-encodes "
                     "(non-ASCII, #, %, &), use RailTrackNative.fmu: the same variables and "
                     "numbers, no Python.")
        host = ("<p>The slave runs in Python inside the host process: it needs Python 3 "
                "with numpy (the load-scheduled run also scipy) importable there. ")
        if export == "railtrack":
            major, minor = sys.version_info[:2]
            host += (f"Linux: railtrack's export layer, built for Python {major}.{minor} "
                     "(another version is refused at fmi2Instantiate); it links libpython, so "
                     "a host that is not Python needs no preloading where the loader finds "
                     "it (else preload it); any extraction path works. Windows: PythonFMU's "
                     f"export layer: {pythonfmu}</p>")
        else:
            host += f"PythonFMU's export layer: {pythonfmu[0].upper()}{pythonfmu[1:]}</p>"
    else:
        title = f"RailTrack native FMU, FMI {version}: co-simulation and model exchange"
        via = " (or, FMI 2.0, fmi2SetRealInputDerivatives)"
        rates = "all rates 0 is a zero-order hold. Model exchange ignores the rate inputs."
        scheduled = ("co-simulation, the rate inputs as above, and model exchange (every grid "
                     "fit's states and the filter's, filtered_load and filtered_load_rate, "
                     "are continuous states)" if me_scheduled else
                     "co-simulation only, the rate inputs as above")
        host = ""
    return (f"<html><head><meta charset='utf-8'><title>{escape(title)}</title></head><body>"
            f"<h1>{escape(title)}</h1>"
            "<p>Vertical track dynamics under one wheel: the state-space fit of the causal rail "
            "receptance, linearised about the static wheel load. Valid 6-700 Hz.</p>"
            f"<p>Pads: {pads}. Static load served: {loads} N.</p>"
            "<p>Co-simulation: the response to the force over each step is exact for the "
            "fitted model when the force is the Taylor cubic F + F' s + F'' s^2/2 + F''' s^3/6 "
            f"given by contact_force and contact_force_rate, _rate2, _rate3{via}; {rates}</p>"
            "<p>Any static_load in the range: the positive blend of the fits at the two "
            "neighbouring grid loads (models/load_fits), static_deflection the cubic Hermite "
            f"curve through the grid's w0. load_filter_frequency > 0 ({scheduled}): the "
            "load-scheduled model "
            "w = w0(Fm) + sum_i lam_i(Fm) y_i, y_i = alpha_i * (F - Fm), Fm the contact force "
            "through a critically damped 2nd-order filter at that corner frequency.</p>"
            f"{wheels}{host}"
            "<table border='1'><tr><th>vr</th><th>name</th><th>causality</th><th>unit</th>"
            f"<th>description</th></tr>{rows}</table></body></html>")


def default_experiment_xml():
    """The ``DefaultExperiment`` element of every track FMU (the harness's step)."""
    return f'<DefaultExperiment startTime="0" stopTime="{STOP_TIME}" stepSize="{STEP_SIZE}"/>'


# ---- build -------------------------------------------------------------------------------

def _compile(cc, sources, include_dirs, target, extra=()):
    cmd = [cc, *CFLAGS, "-shared", *extra, *(f"-I{d}" for d in include_dirs),
           *map(str, sources), "-o", str(target), "-lm"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except FileNotFoundError:
        raise RailtrackError(f"building the native FMU needs a C compiler: {cc!r} not found "
                             "(install gcc, or set CC)") from None
    if res.returncode != 0:
        raise RailtrackError(f"compiling the native FMU failed ({' '.join(cmd)}):\n"
                             f"{res.stderr.strip()}")


def fmi_header_dir():
    """fmpy's copy of the FMI 2.0 and 3.0 C headers."""
    from ..extras import need
    return Path(need("fmpy", "building the native FMUs").__path__[0]) / "c-code"


def checked_sources(src_dir, files, what):
    """The bytes of ``files`` in ``src_dir`` (what the GUIDs hash), or a RailtrackError
    naming the missing ones (``what``: "native FMU", "bay FMU")."""
    missing = [f for f in files if not (src_dir / f).is_file()]
    if missing:
        raise RailtrackError(f"{what} sources missing in {src_dir}: {', '.join(missing)}")
    return b"".join((src_dir / f).read_bytes() for f in files)


def guids(seed):
    """The FMI 2.0 GUID and the FMI 3.0 instantiation token of a build, from the
    ``hashlib.sha256`` of its sources and fits."""
    return ("{" + str(uuid.UUID(bytes=seed.digest()[:16])) + "}",
            "{" + str(uuid.UUID(bytes=seed.digest()[16:32])) + "}")


def stage_sources(srcs, src_dir, sources, headers, version, ident):
    """Copy ``sources`` and ``headers`` of ``src_dir`` and the FMI headers into the
    archive's ``sources/`` folder ``srcs`` (created), with FMI 3.0's
    ``buildDescription.xml`` of ``ident``."""
    srcs.mkdir(parents=True)
    for f in sources + headers:
        shutil.copy2(src_dir / f, srcs / f)
    hdr = fmi_header_dir()
    for f in FMI_HEADERS[version]:
        shutil.copy2(hdr / f, srcs / f)
    if version == "3.0":
        (srcs / "buildDescription.xml").write_text(build_description(sources, ident))


def compile_binaries(root, srcs, sources, version, ident, cross=True):
    """Compile ``sources`` (in ``srcs``) into ``binaries/`` of the FMU folder ``root``:
    Linux always, Windows when :data:`MINGW` is on the PATH and ``cross``."""
    linux, win = PLATFORMS[version]
    (root / "binaries" / linux).mkdir(parents=True)
    _compile(os.environ.get("CC", "cc"), [srcs / f for f in sources], [srcs],
             root / "binaries" / linux / f"{ident}.so", ["-fPIC"])
    if cross and shutil.which(MINGW):
        (root / "binaries" / win).mkdir(parents=True)
        _compile(MINGW, [srcs / f for f in sources], [srcs],
                 root / "binaries" / win / f"{ident}.dll", ["-static-libgcc"])


def move_into_place(src, target):
    """Move the finished archive ``src`` to ``target`` through ``target.fmu.tmp``, so that
    ``target`` is never a partial file."""
    partial = target.with_suffix(".fmu.tmp")
    shutil.move(str(src), str(partial))
    partial.replace(target)
    return target


def pack(root, out, ident):
    """Zip the FMU folder ``root`` into ``out/<ident>.fmu`` (moved into place when whole)."""
    archive = root.parent / f"{ident}.fmu"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as z:
        for path in sorted(root.rglob("*")):
            if path.is_file():
                z.write(path, path.relative_to(root).as_posix())
    return move_into_place(archive, out / f"{ident}.fmu")


def build_native(out, docs, src_dir, version="2.0", cross=True, load_fits=None,
                 me_scheduled=False):
    """Build the native FMU for FMI ``version`` into folder ``out``; returns its path.

    ``docs`` are the fit documents, ``src_dir`` the folder with the C sources; ``load_fits``
    the load-fits documents of the pads (several wheels: the bogie's), which then replace
    ``docs``: the FMU serves every load of their range (:func:`pad_sets`). ``me_scheduled``
    (one wheel): model exchange also runs the load-scheduled model (every grid fit's states
    are continuous states, :func:`railtrack.fmu.ctables.me_states`). The archive is
    assembled in a temporary folder and moved into place only when complete.
    """
    src_dir = Path(src_dir)
    ident = NATIVE2_NAME if version == "2.0" else NATIVE3_NAME
    sources = C_SOURCES[version]
    code = checked_sources(src_dir, sources + HEADERS, "native FMU")
    sets = pad_sets(docs, load_fits)
    data = repr([(s["load_min"], s["load_max"], s["origins"], [
        (d["pad"], d["static_load"], d["A"], d["B"], d["C"], d["static_deflection"],
         d.get("static_compliance")) for d in s["fits"]]) for s in sets])
    guid2, guid3 = guids(hashlib.sha256(code + (data + ("|me_scheduled" if me_scheduled
                                                         else "")).encode()))
    guid = guid2 if version == "2.0" else guid3
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with scratch_dir("railtrack_native_") as tmp:
        root = Path(tmp) / ident
        srcs = root / "sources"
        stage_sources(srcs, src_dir, sources, HEADERS, version, ident)
        (srcs / "railtrack_fits.h").write_text(fit_header(docs, guid2, guid3, load_fits,
                                                          me_scheduled))
        (root / "modelDescription.xml").write_text(
            model_description(version, docs, guid, sources, load_fits, me_scheduled),
            encoding="utf-8")
        if n_ports(docs) > 1:  # a multi-port FMU names its fit (parameters, positions)
            (root / "resources" / "railtrack_fits").mkdir(parents=True)
            (root / "resources" / "railtrack_fits" / "bogie.json").write_text(
                json.dumps(docs[0]))
        (root / "documentation").mkdir()
        (root / "documentation" / "index.html").write_text(
            documentation(docs, load_fits, version, me_scheduled=me_scheduled),
            encoding="utf-8")
        compile_binaries(root, srcs, sources, version, ident, cross)
        return pack(root, out, ident)
