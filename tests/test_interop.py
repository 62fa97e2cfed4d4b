"""State-space interop: the fitted model as scipy.signal and python-control systems."""
import warnings

import numpy as np
import pytest

from railtrack.extras import MissingExtraError
from railtrack.statespace.fits import load_fit, model_of
from railtrack.frequency.receptance import rail_receptance
from railtrack.statespace.siso import StateSpace

# a single-degree-of-freedom oscillator: receptance 1/(k - m ω² + i c ω), in closed form
M, K, C = 200.0, 1e8, 2e4  # kg, N/m, N s/m


def oscillator():
    A = np.array([[0.0, 1.0], [-K / M, -C / M]])
    return StateSpace(A, np.array([0.0, 1.0 / M]), np.array([1.0, 0.0]), 0.0)


def closed_form(w):
    return 1.0 / (K - M * w ** 2 + 1j * C * w)


W = 2 * np.pi * np.geomspace(1.0, 5000.0, 60)  # rad/s


def rel(a, b):
    return float(np.max(np.abs(a / b - 1)))


def test_to_scipy_shapes_and_frequency_response():
    sys = oscillator().to_scipy()
    assert (sys.A.shape, sys.B.shape, sys.C.shape, sys.D.shape) == ((2, 2), (2, 1), (1, 2), (1, 1))
    assert sys.dt is None  # continuous time
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy's zpk conversion warns about conditioning
        _, h = sys.freqresp(W)
    # scipy's freqresp converts to zeros/poles/gain first; measured 9.3e-8
    err = rel(h, closed_form(W))
    assert err < 5e-7, f"scipy freqresp vs closed form: max rel error {err:.2e}"
    n = sys.A.shape[0]
    direct = np.array([(sys.C @ np.linalg.solve(1j * w * np.eye(n) - sys.A, sys.B))[0, 0]
                       for w in W])
    err = rel(direct, closed_form(W))
    assert err < 1e-12, f"scipy matrices vs closed form: max rel error {err:.2e}"


def test_to_control_shapes_and_frequency_response():
    control = pytest.importorskip("control", reason="python-control is in the [test] extra")
    sys = oscillator().to_control()
    assert isinstance(sys, control.StateSpace)
    assert (sys.ninputs, sys.noutputs, sys.nstates) == (1, 1, 2) and sys.dt == 0
    err = rel(np.asarray(sys(1j * W)).ravel(), closed_form(W))
    assert err < 1e-12, f"control freqresp vs closed form: max rel error {err:.2e}"


def test_fitted_track_model_converts(params):
    model = model_of(load_fit(params, "medium"))
    own = model(1j * W)
    # the converted system evaluated from its own matrices (a linear solve, not our modal sum)
    sys = model.to_scipy()
    n = sys.A.shape[0]
    direct = np.array([(sys.C @ np.linalg.solve(1j * w * np.eye(n) - sys.A, sys.B))[0, 0]
                       + sys.D[0, 0] for w in W])
    err = rel(direct, own)
    assert err < 1e-11, f"scipy matrices vs own model: max rel error {err:.2e}"
    # scipy's freqresp goes through zeros/poles/gain (badly conditioned at order 14, it
    # warns): measured 5.2e-6 over 1-5000 Hz, bound 2e-5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, h = sys.freqresp(W)
    err = rel(h, own)
    assert err < 2e-5, f"scipy freqresp vs own model: max rel error {err:.2e}"
    # and the converted model is still the track: within the fit's own error on 6-700 Hz
    f = np.linspace(6.0, 700.0, 200)
    alpha = rail_receptance(params, "medium", f, "causal").alpha
    direct = np.array([(sys.C @ np.linalg.solve(2j * np.pi * x * np.eye(n) - sys.A, sys.B))[0, 0]
                       + sys.D[0, 0] for x in f])
    doc = load_fit(params, "medium")
    err = rel(direct, alpha)
    assert err <= doc["max_rel_error_6_700"] * 1.05, (
        f"fitted model vs analytical causal receptance 6-700 Hz: {err:.3e}")


def test_fitted_track_model_to_control(params):
    pytest.importorskip("control", reason="python-control is in the [test] extra")
    model = model_of(load_fit(params, "medium"))
    sys = model.to_control()
    assert (sys.ninputs, sys.noutputs, sys.nstates) == (1, 1, model.order)
    err = rel(np.asarray(sys(1j * W)).ravel(), model(1j * W))
    assert err < 1e-10, f"control freqresp vs own model: max rel error {err:.2e}"
    # static gain: the DC value of the converted system is the fit's static deflection per N
    dc = float(np.real(sys(0j)))
    assert dc == pytest.approx(model.static_gain, rel=1e-10, abs=0)


def test_to_control_without_python_control_names_the_extra(monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "control", None)
    with pytest.raises(MissingExtraError) as exc:
        oscillator().to_control()
    msg = str(exc.value)
    assert "railtrack[control]" in msg and "to_control" in msg and "\n" not in msg
