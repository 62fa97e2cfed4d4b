"""RailTrackBay: the track under a wheel rolling over discrete supports, as an FMI 2.0
co-simulation slave (PythonFMU).

    q' = A q + B (F − Q),   rail_displacement = w0(ξ) + δ(ξ; V) + C(ξ) q,   ξ = (x mod d)/d,

``A``, ``B`` common to the bay, ``C(ξ)`` and ``w0(ξ)`` the blend of the fits at the knots
``u_j = sin²(π ξ_j)`` with the weights ``1 − λ``, ``λ`` (``λ`` linear in ``u = sin²(π ξ)``
between neighbouring knots): non-negative and summing to 1, so the model is passive at
every ξ (the native FMUs' ``railtrack_bay_model.c`` and railtrack's ``BayTrack`` are the
same model, without δ). ``rail_velocity = (V/d)(w0'(ξ) + δ'(ξ; V) + C'(ξ) q) +
C(ξ)(A q + B (F − Q))``; δ the moving static load (docs/model.md (12.4)): its Fourier
series over the bay, the coefficients tabulated in V (``wheel_speed``), Catmull–Rom between
the speeds, as the native FMUs.

Over a step from ``t0`` the force is the Taylor cubic of ``contact_force`` and its rates
(inputs 10–12) and the wheel position ``wheel_position + wheel_speed τ`` (inputs 15, 16);
the state is stepped exactly for the cubic, the outputs are taken at the end position.
The value references are the native bay FMUs': 0–13 as the one-wheel FMUs, 15
``wheel_position``, 16 ``wheel_speed``, 17 ``bay``, 18 ``support``, 19 ``beam`` (14 is
FMI 3.0's ``time``, absent here).

The fits travel in the resources (``railtrack_bay_fits/<pad>.json``); needs numpy only and
never imports railtrack. An unknown pad, a static load other than the fits', a non-zero
``load_filter_frequency`` or a missing fit raises in exitInitializationMode (PythonFMU:
fmi2Fatal, reason logged); a refused step (step size <= 0, not starting where the last
ended, non-finite input) is fmi2Discard with the reason logged.
"""
import json
import math
from bisect import bisect_right
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

PADS = ("soft", "medium", "stiff")
FIT_FOLDER = "railtrack_bay_fits"
CACHE_SIZE = 32
SERIES_BELOW = 0.5  # |λh| below which the step integrals are summed as series
_IN, _OUT = Fmi2Causality.input, Fmi2Causality.output
_PAR, _CALC = Fmi2Causality.parameter, Fmi2Causality.calculatedParameter
_CONT, _FIXED = Fmi2Variability.continuous, Fmi2Variability.fixed
# (value reference, type, name, causality, variability, description)
VARIABLES = (
    (0, Real, "contact_force", _IN, _CONT, "total compressive wheel-rail contact force [N]"),
    (1, Real, "rail_displacement", _OUT, _CONT,
     "total rail displacement at the contact, static + dynamic, positive downward [m]"),
    (2, Real, "rail_velocity", _OUT, _CONT, "rail velocity at the contact, positive downward "
     "[m/s]"),
    (3, String, "pad", _PAR, _FIXED, "rail-pad characteristic: soft, medium or stiff"),
    (4, Real, "static_load", _PAR, _FIXED, "static wheel load of the bay fits [N]"),
    (5, Real, "static_deflection", _CALC, _FIXED,
     "static rail deflection with the wheel where it is at initialisation [m]"),
    (6, Real, "fit_band_low", _CALC, _FIXED, "lower end of the fitted band [Hz]"),
    (7, Real, "fit_band_high", _CALC, _FIXED, "upper end of the fitted band [Hz]"),
    (8, Integer, "fit_order", _CALC, _FIXED, "order of the state-space model"),
    (9, String, "damping_law", _CALC, _FIXED, "damping law of the fitted track"),
    (10, Real, "contact_force_rate", _IN, _CONT, "first derivative of contact_force [N/s]"),
    (11, Real, "contact_force_rate2", _IN, _CONT, "second derivative of contact_force [N/s2]"),
    (12, Real, "contact_force_rate3", _IN, _CONT, "third derivative of contact_force [N/s3]"),
    (13, Real, "load_filter_frequency", _PAR, _FIXED, "0 only (the fits are at one load) [Hz]"),
    (15, Real, "wheel_position", _IN, _CONT,
     "position of the wheel along the rail at the communication point, 0 above a sleeper [m]"),
    (16, Real, "wheel_speed", _IN, _CONT, "rate of wheel_position over the step [m/s]"),
    (17, Real, "bay", _CALC, _FIXED, "sleeper bay [m]"),
    (18, String, "support", _CALC, _FIXED, "track support model: discrete"),
    (19, String, "beam", _CALC, _FIXED, "rail beam model"),
)
VR_STEP = [0, 10, 11, 12, 15, 16]  # the host's per-step inputs (fast path)
VR_OUTPUTS = [1, 2]


class _Bay:
    """One pad's bay fit: modal data for exact stepping and the blend over the bay."""

    def __init__(self, doc):
        self.A = np.asarray(doc["A"], dtype=float)
        n = self.A.shape[0]
        self.B = np.asarray(doc["B"], dtype=float).reshape(n)
        self.C = np.asarray(doc["C"], dtype=float).reshape(-1, n)
        self.u = np.asarray(doc["knots_u"], dtype=float)
        self.w0 = np.asarray(doc["static_deflection"], dtype=float)
        self.static_load, self.bay = float(doc["static_load"]), float(doc["bay"])
        if (self.C.shape[0] != self.u.size or self.w0.size != self.u.size or self.u.size < 2
                or not all(np.all(np.isfinite(a)) for a in (self.A, self.B, self.C, self.w0))):
            raise ValueError("A, B, C, knots shapes or values are not a valid bay fit")
        self.ulist = self.u.tolist()
        self.CA = self.C @ self.A
        self.CB = self.C @ self.B
        self.band = tuple(float(b) for b in doc.get("fit_band", (1.0, 5000.0)))
        self.order, self.damping = n, str(doc.get("damping", "causal"))
        self.beam = str(doc.get("beam", ""))
        ms = doc["moving_static_load"]
        self.ms_c = np.asarray(ms["re"], dtype=float) + 1j * np.asarray(ms["im"], dtype=float)
        self.ms_dv = float(ms["speeds"][1] - ms["speeds"][0])
        self.ms_k = np.arange(self.ms_c.shape[1])
        self._ms_v, self._ms_ck = None, None
        self._lam, self._V = np.linalg.eig(self.A)
        self._VinvB = np.linalg.solve(self._V, self.B)
        self._Vinv = np.linalg.inv(self._V)

    def weights(self, x):
        """``(j, λ, dλ/dξ)`` of the blend at wheel position ``x`` (m)."""
        xi = (x / self.bay) % 1.0
        s = math.sin(math.pi * xi)
        u = s * s
        j = min(max(bisect_right(self.ulist, u) - 1, 0), len(self.ulist) - 2)
        du = self.ulist[j + 1] - self.ulist[j]
        lam = (u - self.ulist[j]) / du
        return j, min(max(lam, 0.0), 1.0), math.pi * math.sin(2 * math.pi * xi) / du

    def static_deflection(self, x):
        j, lam, _ = self.weights(x)
        return float((1 - lam) * self.w0[j] + lam * self.w0[j + 1])

    def moving_coefficients(self, v):
        """The table's coefficients at speed ``v`` ≥ 0 (m/s): Catmull-Rom in v through 0
        with c(−V) = conj c(V), held beyond the table (the C model's
        ``moving_coefficients``); kept for the next call, since a run mostly keeps its
        speed."""
        if v == self._ms_v:
            return self._ms_ck
        c, n = self.ms_c, self.ms_c.shape[0]
        s = v / self.ms_dv
        j = int(s) if s < n - 2 else n - 2
        t = min(s - j, 1.0)
        p0 = c[j - 1] if j > 0 else np.conj(c[1])  # c(−V) = conj c(V)
        p1, p2 = c[j], c[j + 1]
        p3 = c[j + 2] if j + 2 < n else 2.0 * p2 - p1
        self._ms_ck = 0.5 * (2.0 * p1 + t * ((p2 - p0) + t * ((2.0 * p0 - 5.0 * p1 + 4.0 * p2
                                                               - p3)
                                                              + t * (3.0 * (p1 - p2) + p3 - p0))))
        self._ms_v = v
        return self._ms_ck

    def moving_static(self, x, v):
        """``(δ, dδ/dξ)`` of the moving static load at position ``x`` (m), speed ``v``
        (m/s): the series over the bay; backwards mirrors the bay (as the C model)."""
        xi, sign = (x / self.bay) % 1.0, 1.0
        if v < 0:
            v, xi, sign = -v, (1.0 - xi if xi > 0 else 0.0), -1.0
        e = np.exp(2j * np.pi * self.ms_k * xi) * self.moving_coefficients(v)
        return float(np.sum(e.real)), sign * float(np.sum((2j * np.pi * self.ms_k * e).real))

    def outputs(self, q, x, v, dF):
        """Rail displacement and velocity at position ``x`` (m), speed ``v`` (m/s)."""
        j, lam, dlam = self.weights(x)
        y0, y1 = float(self.C[j] @ q), float(self.C[j + 1] @ q)
        r0 = float(self.CA[j] @ q) + self.CB[j] * dF
        r1 = float(self.CA[j + 1] @ q) + self.CB[j + 1] * dF
        w0 = (1 - lam) * self.w0[j] + lam * self.w0[j + 1]
        conv = dlam * ((self.w0[j + 1] - self.w0[j]) + (y1 - y0))
        ms, dms = self.moving_static(x, v)
        return (float(w0 + ms + (1 - lam) * y0 + lam * y1),
                float((1 - lam) * r0 + lam * r1 + v / self.bay * (conv + dms)))

    def hold(self, h):
        """``(Φ, Γ)`` of the cubic force hold: ``q⁺ = Φ q + Γ (ΔF, Ḟ, F̈, F⃛)`` with
        ``γ_j = ∫_0^h e^{λ(h−τ)} τ^j/j! dτ`` per eigenvalue (series for small ``|λh|``)."""
        z = self._lam * h
        e = np.exp(z)
        gam = np.empty((4, z.size), dtype=complex)
        small = np.abs(z) < SERIES_BELOW
        for j in range(4):
            term = np.full(int(small.sum()), 1.0 / math.factorial(j + 1), dtype=complex)
            series = np.zeros_like(term)
            for i in range(30):
                series += term
                term = term * z[small] / (i + j + 2)
            gam[j, small] = h ** (j + 1) * series
            gam[j, ~small] = ((e[~small] - 1) / self._lam[~small] if j == 0 else
                              (gam[j - 1, ~small] - h ** j / math.factorial(j))
                              / self._lam[~small])
        Phi = ((self._V * e) @ self._Vinv).real
        Gam = (self._V @ (gam * self._VinvB[None]).T).real
        return Phi, Gam


class RailTrackBay(Fmi2Slave):
    author = "railtrack"
    description = ("Track under a wheel rolling over discrete supports (support=discrete): "
                   "common-pole state-space fits of the receptance across the sleeper bay, "
                   "blended over the wheel's place in the bay.")
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        folder = Path(self.resources or ".") / FIT_FOLDER
        self._bays, self._load_error = {}, None
        for pad in PADS:
            path = folder / f"{pad}.json"
            if not path.exists():
                continue
            try:
                self._bays[pad] = _Bay(json.loads(path.read_text()))
            except Exception as exc:  # raising here would be fatal at instantiation
                self._load_error = (f"bay fit resource {path.name} is corrupt "
                                    f"({type(exc).__name__}: {exc}); rebuild the FMU")
        if not self._bays and not self._load_error:
            self._load_error = "no bay fit resources in the FMU; rebuild it"
        first = self._bays.get("medium") or next(iter(self._bays.values()), None)
        self._messages = {}
        self._initialised = False
        self.pad = "medium" if "medium" in self._bays else next(iter(self._bays), "medium")
        self._active = first
        self.static_load = first.static_load if first else 0.0
        self.load_filter_frequency = 0.0
        self._uin = [self.static_load, 0.0, 0.0, 0.0, 0.0, 0.0]  # F, F', F'', F''', x, V
        self._force_set = False
        self._x0 = 0.0
        self._q = np.zeros(first.order if first else 1)
        self._time = 0.0
        self._cache = {}
        self._out = [first.static_deflection(0.0) if first else 0.0, 0.0]
        where = {0: 0, 10: 1, 11: 2, 12: 3, 15: 4, 16: 5}
        for vr, kind, name, causality, variability, description in VARIABLES:
            getter = setter = None
            if vr in where:
                k = where[vr]
                getter = (lambda k=k: float(self._uin[k]))
                setter = (lambda v, k=k: self._set_input(k, v))
            elif vr in (1, 2):
                getter = (lambda i=vr - 1: float(self._out[i]))
            elif vr in (3, 4, 13):
                getter = (lambda n=name: getattr(self, n))
                setter = (lambda v, n=name: self._set_parameter(n, v))
            else:
                getter = (lambda n=name: self._calculated(n))
            initial = Fmi2Initial.calculated if causality in (_OUT, _CALC) else None
            var = kind(name, causality=causality, variability=variability, initial=initial,
                       description=description, getter=getter, setter=setter)
            var.value_reference = vr  # 14 (FMI 3.0 time) is left out: register by hand
            self.vars[vr] = var

    def _calculated(self, name):
        bay = self._active
        if bay is None:
            return {"fit_order": 0, "support": "discrete"}.get(name, math.nan if name not in (
                "damping_law", "beam") else "")
        return {"static_deflection": bay.static_deflection(self._x0 if self._initialised
                                                           else self._uin[4]),
                "fit_band_low": bay.band[0], "fit_band_high": bay.band[1],
                "fit_order": bay.order, "damping_law": bay.damping, "bay": bay.bay,
                "support": "discrete", "beam": bay.beam}[name]

    def _set_input(self, k, value):
        self._uin[k] = float(value)
        if k == 0 and not self._initialised:
            self._force_set = True

    def _set_parameter(self, name, value):
        if self._initialised:
            self._log(f"{name} is a fixed parameter: it cannot be set after initialisation "
                      f"(kept {getattr(self, name)!r})")
            return
        setattr(self, name, value)
        if name == "pad" and value in self._bays:
            self._active = self._bays[value]

    def _log(self, text, status=Fmi2Status.error, category="logStatusError"):
        self._messages.setdefault(text, text)  # pythonfmu keeps a reference to every text
        self.log(self._messages[text], status, category)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = float(start_time)

    def exit_initialization_mode(self):
        error = self._load_error
        if not error and self.pad not in self._bays:
            error = f"unknown pad {self.pad!r}; allowed: {', '.join(self._bays)}"
        if not error:
            bay = self._bays[self.pad]
            if not math.isclose(float(self.static_load), bay.static_load, rel_tol=1e-9):
                error = (f"static_load = {self.static_load!r} N, but this FMU serves "
                         f"{bay.static_load!r} N only with pad {self.pad!r}")
            elif self.load_filter_frequency != 0.0:
                error = (f"load_filter_frequency = {self.load_filter_frequency!r} Hz: the "
                         "discrete-support FMU supports only 0")
            elif not all(math.isfinite(v) for v in self._uin):
                error = "contact_force, its rates, wheel_position and wheel_speed must be finite"
        if error:
            self._log(error)
            raise ValueError(error)
        self._active = bay
        self.static_load = bay.static_load
        if not self._force_set:
            self._uin[0] = bay.static_load
        self._q = np.zeros(bay.order)
        self._cache = {}
        self._x0 = self._uin[4]
        self._out = list(bay.outputs(self._q, self._uin[4], self._uin[5],
                                     self._uin[0] - bay.static_load))
        self._initialised = True

    def do_step(self, current_time, step_size):
        h = float(step_size)
        if not self._initialised:
            self._log("doStep refused: the FMU is not initialised")
            return False
        if not (h > 0 and math.isfinite(h)):
            self._log(f"doStep refused: step size must be finite and > 0 s, got {step_size!r}")
            return False
        if abs(current_time - self._time) > 1e-9 * max(1.0, abs(self._time)):
            self._log(f"doStep refused: step from t = {current_time!r} s does not start where "
                      f"the previous one ended ({self._time!r} s)")
            return False
        u = self._uin
        if not math.isfinite(sum(u)):
            self._log("doStep refused: contact_force, its rates, wheel_position and "
                      "wheel_speed must be finite")
            return False
        bay = self._active
        pair = self._cache.get(h)
        if pair is None:
            if len(self._cache) >= CACHE_SIZE:
                self._cache.clear()
            pair = self._cache[h] = bay.hold(h)
        dF = u[0] - bay.static_load
        q = pair[0] @ self._q
        q += pair[1] @ (dF, u[1], u[2], u[3])
        self._q = q
        dF_end = dF + h * (u[1] + h * (u[2] / 2 + h * u[3] / 6))
        self._out = list(bay.outputs(q, u[4] + u[5] * h, u[5], dF_end))
        self._time = current_time + h
        return True

    def set_real(self, vrs, values):
        if vrs == VR_STEP:  # the co-simulation loop's fast path
            self._uin = [float(v) for v in values]
            return
        for vr, value in zip(vrs, values):
            var = self.vars.get(vr)
            if var is None or not isinstance(var, Real) or var.setter is None:
                self._log(f"value reference {vr} is not a settable Real of this FMU")
            else:
                var.setter(value)

    def get_real(self, vrs):
        if vrs == VR_OUTPUTS:
            return list(self._out)
        out = []
        for vr in vrs:
            var = self.vars.get(vr)
            if isinstance(var, Real):
                out.append(float(var.getter()))
            else:
                self._log(f"unknown Real value reference {vr} (read as NaN)")
                out.append(math.nan)
        return out

    def _get_fmu_state(self):
        return {"pad": self.pad, "time": self._time, "u": list(self._uin),
                "q": self._q.tolist(), "out": list(self._out), "x0": self._x0,
                "initialised": self._initialised, "force_set": self._force_set}

    def _set_fmu_state(self, state):
        self.pad = state["pad"]
        self._active = self._bays.get(self.pad, self._active)
        self._time, self._uin = state["time"], list(state["u"])
        self._q = np.array(state["q"], dtype=float)
        self._out, self._x0 = list(state["out"]), state["x0"]
        self._initialised, self._force_set = state["initialised"], state["force_set"]

