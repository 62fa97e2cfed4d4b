"""The harness's per-step arithmetic compiled: the hermite scheme's regular step for one wheel
on a native track FMU, and the simulate table's CSV formatting.

``fmu_src/master/railtrack_master.c`` is compiled by railtrack as it compiles the native FMU
(the same compiler, ``$CC`` else ``cc``, and warnings as errors; :mod:`railtrack.fmu.native`),
once per source and flags, into the FMU build folder (``fmu_build/`` in a source tree, the
user's cache folder otherwise: :data:`railtrack.fmu.build.DEFAULT_OUT`), named by the digest
of what it was built from, and loaded with ctypes. Its stepping loop calls the FMU's own FMI
functions, taken from the library fmpy loaded, on fmpy's instance: nothing of the FMU changes.

Without a C compiler (or off Linux and macOS, or with ``RAILTRACK_MASTER=python``) the Python
loop runs instead (:func:`railtrack.timedomain.schemes._hermite`), with the same results; the
run's metadata says which ran (``master``) and why (``master_note``).
"""
import ctypes
import hashlib
import os
import shutil
import sys
from ctypes import POINTER, c_double, c_int, c_long, c_size_t, c_void_p
from pathlib import Path

import numpy as np

from ..errors import RailtrackError
from ..resources import FMU_SRC, scratch_dir

__all__ = ["MASTER_SOURCE", "MASTER_ENV", "library", "hermite_master", "format_csv",
           "write_csv"]

MASTER_SOURCE = FMU_SRC / "master" / "railtrack_master.c"
MASTER_HEADER = MASTER_SOURCE.with_suffix(".h")  # its types, shared with the test host
MASTER_ENV = "RAILTRACK_MASTER"
"""``python``: never the compiled loop (the reference); unset or ``auto``: compiled when it
can be built."""
EXTRA_FLAGS = ("-fPIC", "-ffp-contract=off")  # no fused multiply-add: Python's rounding
_LIB = {}


class _Fmu(ctypes.Structure):
    _fields_ = [("component", c_void_p), ("set_real", c_void_p), ("do_step", c_void_p),
                ("get_real", c_void_p), ("get_state", c_void_p), ("set_state", c_void_p),
                ("state", c_void_p), ("vr_in", c_void_p), ("vr_out", c_void_p),
                ("n_in", c_size_t), ("n_out", c_size_t)]


class _Wheels(ctypes.Structure):
    _fields_ = [("N", c_long), ("h", c_double), ("Q", c_double), ("C_c", c_double),
                ("delta0", c_double)] + [(n, c_void_p) for n in ("w0", "L0", "L1", "T0",
                                                                   "T1", "Wu", "Wv")]


_CONSTS = ("h", "Q", "C_c", "delta0", "w0", "a", "b", "c", "e", "E", "Bc", "c4", "c3",
           "kd00", "kd01", "kv00", "kv01", "t20", "t21", "t30", "t31", "u20", "u21", "u30",
           "u31")


class _Hermite(ctypes.Structure):
    _fields_ = [(n, c_double) for n in _CONSTS] + [("Wu", c_double * 4), ("Wv", c_double * 4)]


class _Error(ctypes.Structure):
    _fields_ = [("call", c_int), ("status", c_int), ("t", c_double), ("force", c_double)]


def _target(folder):
    from ..fmu.native import CFLAGS
    cc = os.environ.get("CC", "cc")
    key = hashlib.sha256(MASTER_SOURCE.read_bytes() + MASTER_HEADER.read_bytes()
                         + repr((cc, CFLAGS, EXTRA_FLAGS)).encode())
    return Path(folder) / f"railtrack_master_{key.hexdigest()[:16]}.so", cc


def library(folder=None):
    """The compiled library (``ctypes.CDLL``), built when missing; ``(None, reason)`` when it
    cannot be: ``(lib, None)`` otherwise. ``folder``: where it is cached (default the FMU
    build folder; a folder that cannot be written: a temporary one for this process)."""
    if os.environ.get(MASTER_ENV, "auto") == "python":
        return None, f"{MASTER_ENV}=python"
    if not (sys.platform.startswith("linux") or sys.platform == "darwin"):
        return None, f"the compiled master is built on Linux and macOS only ({sys.platform})"
    from ..fmu.build import DEFAULT_OUT
    folder = Path(DEFAULT_OUT if folder is None else folder)
    if folder in _LIB:
        return _LIB[folder]
    target, cc = _target(folder)
    if shutil.which(cc) is None:
        return None, f"no C compiler ({cc!r} not found; install gcc or set CC)"
    try:
        lib = _load(target, cc)
    except (OSError, RailtrackError) as exc:
        try:  # an unwritable cache folder: built for this process
            with scratch_dir("railtrack_master_") as tmp:
                lib = _load(Path(tmp) / target.name, cc)  # mapped after the file is removed
        except (OSError, RailtrackError) as exc2:
            return None, f"the compiled master could not be built ({exc}; {exc2})"
    _declare(lib)
    _LIB[folder] = (lib, None)
    return _LIB[folder]


def _load(target, cc):
    """The library at ``target``, built when missing; rebuilt when it does not load (a
    truncated or foreign file) or lacks the functions."""
    if target.is_file():
        try:
            lib = ctypes.CDLL(str(target))
            lib.rt_hermite_run, lib.rt_wheels_run, lib.rt_format_csv
            return lib
        except (OSError, AttributeError):
            pass  # rebuilt below; a new file, so the mapping of the bad one is not reused
    _build(target, cc)
    lib = ctypes.CDLL(str(target))
    if not all(hasattr(lib, f) for f in ("rt_hermite_run", "rt_wheels_run",
                                         "rt_format_csv")):
        # the loader kept the foreign library of that path: a fresh path for this process
        raise RailtrackError(f"{target} was replaced while loaded")
    return lib


def _build(target, cc):
    from ..fmu.native import _compile
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{target.name}.pid{os.getpid()}.tmp")
    try:
        _compile(cc, [MASTER_SOURCE], [MASTER_SOURCE.parent], partial, EXTRA_FLAGS)
        partial.replace(target)  # atomic: another process sees the old file or the whole one
    finally:
        partial.unlink(missing_ok=True)


def _declare(lib):
    lib.rt_hermite_run.argtypes = [POINTER(_Fmu), POINTER(_Hermite), c_long, c_long, c_void_p,
                                   c_void_p, c_long, c_void_p, c_void_p, c_void_p,
                                   POINTER(_Error)]
    lib.rt_hermite_run.restype = c_long
    lib.rt_wheels_run.argtypes = [POINTER(_Fmu), POINTER(_Wheels), c_long, c_long, c_void_p,
                                  c_void_p, c_long, c_void_p, c_void_p, c_void_p, c_void_p,
                                  POINTER(_Error)]
    lib.rt_wheels_run.restype = c_long
    lib.rt_format_csv.argtypes = [c_void_p, c_long, c_long, c_void_p, c_long]
    lib.rt_format_csv.restype = c_long


def _fmu_of(track):
    """``(fast, None)``: the track's :class:`~railtrack.fmu.fmicall.FastFMI2` when the
    compiled loop can step it, else ``(None, why not)``."""
    fast = getattr(track, "_fast", None)
    if fast is None or getattr(track, "_n_in", 0) != 4 * getattr(track, "n_ports", 1):
        return None, "the compiled master steps FMUs with the cubic force inputs only"
    if fast.fresh_state:
        return None, "a PythonFMU track: the Python loop (its FMI calls dominate)"
    return fast, None


def _fmu_struct(fast):
    """The FMU's instance, FMI functions (from the library fmpy loaded), state slot and
    value references, for the C loops."""
    dll = fast.slave.dll

    def addr(name):
        return ctypes.cast(dll[name], c_void_p).value

    return _Fmu(fast._c.value, addr("fmi2SetReal"), addr("fmi2DoStep"), addr("fmi2GetReal"),
                addr("fmi2GetFMUstate"), addr("fmi2SetFMUstate"), ctypes.addressof(fast._state),
                ctypes.addressof(fast._vr_in), ctypes.addressof(fast._vr_out), fast.n_in,
                fast.n_out)


def _usable(track, ports):
    """``(lib, fast, None)`` when the compiled loop can step ``track``, else ``(None, None,
    why not)``."""
    if (getattr(track, "n_ports", 1) == 1) != (ports == 1):
        return None, None, ("a multi-port FMU: railtrack.timedomain.cosim_wheels" if ports == 1
                            else "a one-wheel FMU")
    fast, why = _fmu_of(track)
    if fast is None:
        return None, None, why
    lib, why = library()
    return lib, fast, why


def hermite_master(track):
    """``(factory, note)``: a factory of the compiled regular step for ``track``, the
    ``master`` argument of :func:`railtrack.timedomain.schemes._hermite`, or ``None`` and
    why not (then the Python loop runs). Compiled for a one-wheel native FMU with the
    cubic inputs (:class:`railtrack.timedomain.tracks.TrackFMU`); a PythonFMU, the
    in-process model and multi-port FMUs keep the Python loop."""
    lib, fast, why = _usable(track, 1)
    if lib is None:
        return None, why
    fmu = _fmu_struct(fast)
    taken = [0]  # steps the compiled loop took: the run's ``compiled_steps``

    def make(k, h, Q, C_c, delta0, w0, derived, r_arr, dr_arr, rec):
        E, Bc, c4, c3 = derived
        (kd00, kd01), (kv00, kv01) = k.kd0, k.kv0
        (t20, t21), (t30, t31) = k.T0[2], k.T0[3]
        (u20, u21), (u30, u31) = k.T1[2], k.T1[3]
        const = _Hermite(h, Q, C_c, delta0, w0, k.a, k.b, k.c, k.e, E, Bc, c4, c3, kd00, kd01,
                         kv00, kv01, t20, t21, t30, t31, u20, u21, u30, u31,
                         (c_double * 4)(*k.Wu), (c_double * 4)(*k.Wv))
        r_arr = np.ascontiguousarray(r_arr, dtype=float)
        dr_arr = np.ascontiguousarray(dr_arr, dtype=float)
        cols = (c_void_p * 7)(*(c.ctypes.data for c in rec.cols))
        st = (c_double * 10)()
        err = _Error()
        keep = (r_arr, dr_arr, cols, const, fmu)  # alive as long as the closure

        def run(k0, k1, state):
            st[:7] = state
            st[7], st[8], st[9] = rec.fmax, rec.fmin, float(rec.lost_since)
            got = lib.rt_hermite_run(fmu, const, k0, k1, r_arr.ctypes.data,
                                     dr_arr.ctypes.data, rec.every, cols,
                                     rec.lost.ctypes.data, st, err)
            if not keep:  # keeps them alive as long as the closure
                raise AssertionError
            if got < 0:
                raise _error(track, err)
            rec.fmax, rec.fmin, rec.lost_since = st[7], st[8], bool(st[9])
            taken[0] += got - k0
            return got, tuple(st[:7])
        return run
    make.taken = taken
    return make, None


def wheels_master(track):
    """``(factory, note)`` as :func:`hermite_master` for N wheels on a multi-port native FMU
    (:func:`railtrack.timedomain.cosim_wheels.simulate_wheels`): the steps in which every
    wheel stays on the rail are compiled; the others (contact loss, the active set) run in
    Python."""
    lib, fast, why = _usable(track, 2)
    if lib is None:
        return None, why
    fmu = _fmu_struct(fast)
    taken = [0]

    def make(mp, h, Q, C_c, delta0, w0, r_nodes, dr_nodes, every, cols, lost):
        N = w0.size
        arrays = [np.ascontiguousarray(x, dtype=float) for x in (
            w0, mp.L0, mp.L1, mp.T0, mp.T1, mp.Wu, mp.Wv, r_nodes, dr_nodes)]
        const = _Wheels(N, h, Q, C_c, delta0, *(x.ctypes.data for x in arrays[:7]))
        r_arr, dr_arr = arrays[7:]
        if not all(c.flags.c_contiguous and c.dtype == float for c in cols) or \
                not lost.flags.c_contiguous or lost.dtype != np.int8:
            raise RailtrackError("wheels_master: the row arrays must be C-contiguous")
        ptrs = (c_void_p * 6)(*(c.ctypes.data for c in cols))
        st = np.empty(6 * N + 2)
        err = _Error()

        def run(k0, k1, state, extremes, lost_since):
            st[:6 * N] = np.concatenate(state)
            st[6 * N:] = extremes
            flags = lost_since.astype(np.int8)
            got = lib.rt_wheels_run(fmu, const, k0, k1, r_arr.ctypes.data, dr_arr.ctypes.data,
                                    every, ptrs, lost.ctypes.data, st.ctypes.data,
                                    flags.ctypes.data, err)
            if not (arrays and const):  # keeps them alive as long as the closure
                raise AssertionError
            if got < 0:
                raise _error(track, err)
            lost_since[:] = flags.astype(bool)
            taken[0] += got - k0
            return got, [st[i * N:(i + 1) * N].copy() for i in range(6)], tuple(st[6 * N:])
        return run
    make.taken = taken
    return make, None


def _error(track, err):
    """The error :class:`~railtrack.timedomain.tracks.TrackFMU` raises for the same failure."""
    if err.call == 2:
        return track.state_error("save")
    if err.call == 3:
        return track.state_error("restore")
    return track.step_error(err.t, err.force, err.status)


def format_csv(data, lib=None):
    """``data`` (rows, columns) float as CSV lines, each value as ``"%.12g" % value`` (what
    ``numpy.savetxt(fmt="%.12g", delimiter=",")`` writes), a ``memoryview`` of bytes;
    ``None`` without the compiled library."""
    if lib is None:
        lib, _ = library()
        if lib is None:
            return None
    data = np.ascontiguousarray(data, dtype=float)
    rows, ncols = data.shape
    size = rows * ncols * 34 + 64  # at most 33 bytes a value, its separator included
    buf = np.empty(size, dtype=np.uint8)
    n = lib.rt_format_csv(data.ctypes.data, rows, ncols, buf.ctypes.data, size)
    if n < 0:
        raise RailtrackError("format_csv: buffer too small")  # cannot happen (see size)
    return memoryview(buf)[:n]


def write_csv(path, data, header, block=65536):
    """Write the table ``data`` (rows, columns) to ``path`` as ``numpy.savetxt(path, data,
    delimiter=",", header=header, comments="", fmt="%.12g")`` does, in blocks of ``block``
    rows formatted by the compiled library (``numpy.savetxt`` without it)."""
    lib, _ = library()
    if lib is None:
        np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.12g")
        return
    data = np.asarray(data, dtype=float)
    with open(path, "wb") as fh:
        fh.write(header.encode() + b"\n")
        for i in range(0, data.shape[0], block):
            fh.write(format_csv(data[i:i + block], lib))
