"""Fast set + doStep + get on an FMI 2.0 co-simulation FMU that fmpy has loaded.

fmpy's ``FMU2Slave.setReal/doStep/getReal`` build new ctypes arrays on every call and go
through a Python wrapper (logging hook, status check) and ctypes' argument conversion; for
a cheap FMU that is nearly all of the cost of a step. :class:`FastFMI2` binds the three
library functions once, with preallocated value-reference and value arrays and every
argument already a ctypes object (so ctypes converts nothing), and checks each status code
itself: anything above ``fmi2Warning`` raises :class:`FMIStatusError` (a discard
:class:`FMIDiscard`) naming the call, the status and the time. Nothing is added to the FMU:
only the standard ``fmi2SetReal``, ``fmi2DoStep``, ``fmi2GetReal`` and the FMU-state
functions are called, on the library and instance fmpy created.

Measured with ``python benchmarks/bench_fmu.py`` (README, "Benchmarks").
"""
from ctypes import byref, c_double, c_int, c_size_t, c_uint, c_void_p

from ..errors import RailtrackError

__all__ = ["FastFMI2", "FMIStatusError", "FMIDiscard", "STATUS_NAMES"]

STATUS_NAMES = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error",
                4: "fmi2Fatal", 5: "fmi2Pending"}


class FMIStatusError(RailtrackError):
    """An FMI call returned a status above ``fmi2Warning``.

    Attributes: ``call`` (the FMI function, e.g. ``"fmi2DoStep"``), ``status`` (int),
    ``time`` (s, the communication point of the step, or ``None``).
    """

    def __init__(self, call, status, time=None, step=None):
        self.call, self.status, self.time = call, status, time
        where = "" if time is None else f" at t = {time:.9g} s" + (
            "" if step is None else f" (step {step:.9g} s)")
        super().__init__(f"{call} returned {STATUS_NAMES.get(status, status)}{where}; the "
                         "reason is in the FMU's log")


class FMIDiscard(FMIStatusError):
    """``fmi2Discard``: the FMU refused the call (for ``fmi2DoStep``: the step was not
    completed, ``fmi2GetRealStatus(fmi2LastSuccessfulTime)`` says how far it got); the
    instance is still usable, unlike after ``fmi2Error``."""


def _raise(call, status, time=None, step=None):
    raise (FMIDiscard if status == 2 else FMIStatusError)(call, status, time, step)


class FastFMI2:
    """Set inputs, step and get outputs of an FMI 2.0 co-simulation instance in three
    direct library calls.

    Parameters
    ----------
    slave : fmpy.fmi2.FMU2Slave
        Instantiated (``slave.instantiate()`` done) and normally initialised; it keeps
        owning the instance (``terminate``/``freeInstance`` stay the caller's, after
        :meth:`free_state`; ``slave.freeInstance()`` frees a saved state itself and
        disarms this object: any later call raises :class:`~railtrack.errors.RailtrackError`).
    inputs : sequence of int, length n_in
        Value references of the Real inputs that :meth:`step` sets, in the order of
        ``values``.
    outputs : sequence of int, length n_out
        Value references of the Real outputs that :meth:`step` returns, in that order.
    fresh_state : bool
        Free the saved FMU state before :meth:`save_state` saves a new one. FMI 2.0 lets
        ``fmi2GetFMUstate`` overwrite the state it is handed; PythonFMU allocates a new one
        instead and loses the old, so pass ``True`` for PythonFMU slaves.

    Raises
    ------
    FMIStatusError
        From any call whose status is above ``fmi2Warning`` (warnings pass, as in fmpy;
        the FMU's logger has the text); :class:`FMIDiscard` for ``fmi2Discard``.

    Examples
    --------
    >>> from fmpy import extract, read_model_description
    >>> from fmpy.fmi2 import FMU2Slave
    >>> md = read_model_description("RailTrackNative.fmu")
    >>> vr = {v.name: v.valueReference for v in md.modelVariables}
    >>> fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract("RailTrackNative.fmu"),
    ...                 modelIdentifier=md.coSimulation.modelIdentifier)
    >>> fmu.instantiate(); fmu.setupExperiment(startTime=0.0)
    >>> fmu.enterInitializationMode(); fmu.exitInitializationMode()
    >>> fast = FastFMI2(fmu, [vr["contact_force"]], [vr["rail_displacement"]])
    >>> w, = fast.step(0.0, 1e-4, [1.1e5])   # m, at t = 1e-4 s
    >>> fast.free_state(); fmu.terminate(); fmu.freeInstance()
    """

    def __init__(self, slave, inputs, outputs, fresh_state=False):
        if getattr(slave, "component", None) is None or not hasattr(slave, "fmi2DoStep"):
            raise RailtrackError("FastFMI2 needs an instantiated fmpy FMU2Slave")
        inputs, outputs = [int(v) for v in inputs], [int(v) for v in outputs]
        dll = slave.dll
        # fresh function objects (dll[name] makes a new one; fmpy's own, with its argtypes,
        # stay as they are); no argtypes: every argument below is already a ctypes object
        # of the C parameter's type, so ctypes passes it without converting or checking
        self._set, self._do, self._get = (dll[n] for n in ("fmi2SetReal", "fmi2DoStep",
                                                            "fmi2GetReal"))
        self._get_state, self._set_state, self._free = (
            dll[n] for n in ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate"))
        for f in (self._set, self._do, self._get, self._get_state, self._set_state,
                  self._free):
            f.argtypes, f.restype = None, c_int  # fmi2Status is an int enum
        self.slave = slave  # keeps the library and the instance alive
        self._c = c_void_p(slave.component)
        self.n_in, self.n_out = len(inputs), len(outputs)
        self._n_in, self._n_out = c_size_t(self.n_in), c_size_t(self.n_out)
        self._vr_in, self._vr_out = (c_uint * self.n_in)(*inputs), (c_uint * self.n_out)(*outputs)
        self._val, self._out = (c_double * self.n_in)(), (c_double * self.n_out)()
        self._t, self._h, self._true = c_double(0.0), c_double(0.0), c_int(1)
        self._state = c_void_p()
        self._state_ref = byref(self._state)
        self.fresh_state = bool(fresh_state)
        # fmpy's freeInstance frees the instance and unloads the library but keeps the
        # pointers: a later call here would jump into unmapped code (segfault). Hook it (on
        # this slave object only) to free the saved state first and then disarm this object.
        free_instance = slave.freeInstance

        def _free_instance_hook():
            if self._state:
                self.free_state()
            self._disarm()
            free_instance()

        slave.freeInstance = _free_instance_hook

    def _disarm(self):
        def freed(*args):
            raise RailtrackError("FastFMI2: the FMU instance was freed (freeInstance); make "
                                 "a new FastFMI2 for a new instance")
        self._set = self._do = self._get = freed
        self._get_state = self._set_state = self._free = freed

    def step(self, t, h, values):
        """Set the inputs, step ``[t, t + h]``, return the outputs at ``t + h``.

        Parameters
        ----------
        t, h : float
            Communication point and step size, s.
        values : sequence of float, length n_in
            The inputs, in the order of ``inputs`` (held or extrapolated by the FMU as its
            inputs' definitions say).

        Returns
        -------
        list of float, length n_out
            The outputs, in the order of ``outputs``.
        """
        try:
            self._val[:] = values
        except (TypeError, ValueError):
            raise RailtrackError(f"FastFMI2.step: values must be {self.n_in} numbers, got "
                                 f"{values!r}") from None
        c = self._c
        s = self._set(c, self._vr_in, self._n_in, self._val)
        if s:
            if s > 1:
                _raise("fmi2SetReal", s, t)
        self._t.value, self._h.value = t, h
        s = self._do(c, self._t, self._h, self._true)
        if s:
            if s > 1:
                _raise("fmi2DoStep", s, t, h)
        s = self._get(c, self._vr_out, self._n_out, self._out)
        if s:
            if s > 1:
                _raise("fmi2GetReal", s, t + h)
        return self._out[:]

    def save_state(self):
        """Save the instance's state in the one slot this object holds
        (``fmi2GetFMUstate``; the slot is reused)."""
        if self.fresh_state and self._state:
            self.free_state()
        s = self._get_state(self._c, self._state_ref)
        if s > 1:
            _raise("fmi2GetFMUstate", s)

    def restore_state(self):
        """Restore the state :meth:`save_state` saved (``fmi2SetFMUstate``)."""
        if not self._state:
            raise RailtrackError("restore_state before save_state: no FMU state saved")
        s = self._set_state(self._c, self._state)
        if s > 1:
            _raise("fmi2SetFMUstate", s)

    def free_state(self):
        """Free the saved state (``fmi2FreeFMUstate``); call it before ``freeInstance``."""
        if self._state:
            s = self._free(self._c, self._state_ref)
            self._state.value = None
            if s > 1:
                _raise("fmi2FreeFMUstate", s)
