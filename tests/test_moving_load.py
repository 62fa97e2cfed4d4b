"""The moving static load δ(ξ; V) (railtrack.frequency.moving_load, docs/model.md (12.4))
against two references written for the tests, neither importing railtrack:

- on uniform linear supports (the track does not change as the load moves) the periodic
  track's moving Green's function (``tests/moving_wheel_floquet.py``, a κ-integral over
  lattice sums): its harmonics ``2 Q A_m(0)`` at V less those at V → 0;
- on the preloaded bilinear supports the moving-load FE track
  (``tests/moving_wheel_reference.moving_load_lines``: cubic-Lagrange Timoshenko rail,
  every support its own bilinear pad and ballast with the viscous law on its tangent,
  Newmark with the branches iterated): the rail's harmonics under the moving load against
  its quasi-static ones.
"""
import dataclasses

import numpy as np
import pytest

from discrete_reference import Rail
from moving_wheel_reference import Supports, moving_load_lines
from railtrack.errors import ParameterError
from railtrack.frequency.moving_load import moving_static_load
from railtrack.track.parameters import load_parameters

PAD, BEAM = "medium", "timoshenko"


@pytest.fixture(scope="module")
def params():
    return dataclasses.replace(load_parameters(), eta_rail=0.0)  # the references' rail


def _w0_harmonics(m, orders):
    k = np.asarray(orders)
    return 2 * np.mean(m.w0[:, None] * np.exp(-2j * np.pi * np.outer(m.xi, k)), axis=0)


def _against_the_moving_green_function(params, monkeypatch, damping, support):
    """Largest |railtrack − reference| / max|reference| of δ's harmonics 1–3 on uniform
    linear supports (the medium pad's and ballast's elastic parts: the transition moved out
    of reach), per speed 80 and 160 km/h; ``support(ν)`` the reference's support law."""
    import railtrack.track.discrete_equilibrium as de
    import railtrack.track.supports as su
    from moving_wheel_floquet import moving_receptance
    from test_moving_wheel_reference import BALLAST, D, MS, PAD as PAD_LAW, Q, RAIL

    def linear(variant, law="bilinear"):
        far = 1.0  # m: no support reaches it
        return su.SupportLaw(dataclasses.replace(variant.pad_fit.law, u_transition=far),
                             dataclasses.replace(variant.ballast_fit.law, u_transition=far),
                             law, variant.pad_curve, variant.params.ballast)
    monkeypatch.setattr(de, "support_law", linear)
    # the same track on both sides: the reference's constants are its own
    law = params.variant(PAD)
    assert law.pad_fit.law.k_elastic == pytest.approx(PAD_LAW[0], rel=1e-12)
    assert law.ballast_fit.law.k_elastic == pytest.approx(BALLAST[0], rel=1e-12)
    assert params.sleeper_mass / 2 == MS and params.d == D and params.load == Q
    speeds = np.array([80.0, 160.0]) / 3.6
    m = moving_static_load(params, PAD, speeds, BEAM, damping=damping)
    errors = []
    for V, ours in zip(speeds, m.harmonics([1, 2, 3])):
        ref = 2 * Q * (moving_receptance(0.0, [1, 2, 3], RAIL, D, support, V,
                                         kmax=200.0, dk=0.05)
                       - moving_receptance(0.0, [1, 2, 3], RAIL, D, support, 0.3,
                                           kmax=200.0, dk=0.05))
        errors.append(np.abs(ours - ref).max() / np.abs(ref).max())
    return np.array(errors)


def test_on_uniform_supports_it_is_the_moving_green_function(params, monkeypatch):
    """Viscous dampers, sleeper, no rail loss: δ's harmonics 1–3 against the moving Green's
    function's. Measured: 80 km/h 1.0e-2, 160 km/h 2.7e-2 of the largest harmonic (the 2V/d
    line there: 1.031 against 1.032 µm)."""
    from test_moving_wheel_reference import support_dynamic
    err = _against_the_moving_green_function(params, monkeypatch, "viscous", support_dynamic)
    assert np.all(err < 0.08), err


def test_on_uniform_supports_with_the_causal_law(params, monkeypatch):
    """The same with the fits' causal layer law (the law of the FMUs' tables; the viscous
    one above is the FE track's): the generalised Maxwell factor
    ``g0 + Σ g iωτ/(1 + iωτ)`` evaluated here from the parameter set's coefficients,
    Hermitian in ω. Measured: 80 km/h 2.2e-2, 160 km/h 4.9e-2 (the 3V/d line 1.031 against
    0.965 µm; 0.981 with a ring of 48 bays: the ring's size)."""
    from test_moving_wheel_reference import BALLAST, MS, PAD as PAD_LAW
    pd, bd = params.layer_damping(PAD)
    cp, cb = pd.causal.to_dict(), bd.causal.to_dict()

    def maxwell(c, nu):
        a = np.abs(nu)[..., None] * np.asarray(c["tau"])
        f = c["g0"] + (np.asarray(c["g"]) * 1j * a / (1 + 1j * a)).sum(-1)
        return np.where(nu < 0, np.conj(f), f)

    def support(nu):
        p, b = PAD_LAW[0] * maxwell(cp, nu), BALLAST[0] * maxwell(cb, nu)
        return p * (b - MS * nu**2) / (p + b - MS * nu**2)
    err = _against_the_moving_green_function(params, monkeypatch, "causal", support)
    assert np.all(err < 0.12), err


def _fe(params, speed):
    v = params.variant(PAD)
    pad, bal = v.pad_fit.law, v.ballast_fit.law
    sup = Supports((pad.k_elastic, pad.k_rigid, pad.u_transition),
                   (bal.k_elastic, bal.k_rigid, bal.u_transition),
                   params.pad_damping.eta / (2 * np.pi * params.pad_damping.f_viscous),
                   params.ballast_damping.eta / (2 * np.pi * params.ballast_damping.f_viscous),
                   params.sleeper_mass / 2)
    rail = Rail(params.EI, params.m, params.kappa * params.G * params.A,
                params.m * params.I / params.A, 0.0)
    # 12 elements and 400 steps per bay: within 0.1 dB of 6 and 100 (the FE's convergence)
    ml = moving_load_lines(rail, params.d, sup, load=params.load, speed=speed,
                           elements_per_bay=12, steps_per_bay=400)
    return ml["moving"] / ml["static"]


@pytest.mark.parametrize("kmh", [80.0, 160.0])
def test_on_preloaded_supports_it_is_the_moving_load_fe_track(params, kmh):
    """The rail under the moving 100 kN over its quasi-static value, ``(w0_m + δ_m)/w0_m``,
    at V/d and 2V/d, against the FE track's moving/static ratio. Measured (railtrack, FE):
    80 km/h +0.32/+0.27 dB, −0.01/−0.35 dB; 160 km/h +0.01/−0.19 dB, +3.89/+3.91 dB; the
    phases within 0.17 rad. With the damping law inside the tangent's modulation
    (``k_t(t) f(∂t) u``) both speeds fail; a frozen track (the tangents held at the load's
    present place) gives +0.02 dB at 2V/d, 160 km/h (docs/model.md 12)."""
    V = kmh / 3.6
    m = moving_static_load(params, PAD, [V], BEAM, damping="viscous")
    w0 = _w0_harmonics(m, [1, 2])
    ours = (w0 + m.harmonics([1, 2])[0]) / w0
    ref = _fe(params, V)
    db = 20 * np.log10(np.abs(ours) / np.abs(ref))
    assert np.all(np.abs(db) < 0.6), (kmh, 20 * np.log10(np.abs(ours)),
                                      20 * np.log10(np.abs(ref)))
    assert np.all(np.abs(np.angle(ours / ref)) < 0.4), (np.angle(ours), np.angle(ref))
    if kmh == 160.0:  # the line the quasi-static model misses is there
        assert 20 * np.log10(abs(ours[1])) > 3.0


def test_bad_arguments_name_the_parameter(params):
    with pytest.raises(ParameterError, match="damping must be one of causal, viscous"):
        moving_static_load(params, PAD, [40.0], BEAM, damping="hysteretic")
    with pytest.raises(ParameterError, match="speeds must be finite and > 0"):
        moving_static_load(params, PAD, [0.0], BEAM)
    with pytest.raises(ParameterError, match="n_xi must be a multiple of n_nodes"):
        moving_static_load(params, PAD, [40.0], BEAM, n_xi=50)
