"""The rigid wheel of the time domain, ``M ü = Q − F`` (docs/model.md section 7), against the
closed form of a mass under a constant force: through ``railtrack.timedomain.cosim.wheel_step`` and
through ``simulate``'s loop with a stub track (free fall after loss of contact; a contact
held at constant compression)."""
import math

import numpy as np
import pytest

from railtrack.timedomain.cosim import simulate, wheel_step
import reference as R

P = R.read_toml()
T = R.Track(P)


@pytest.mark.parametrize("h", [1e-6, 1e-5, 1e-4, 1e-3])
def test_wheel_step_is_exact_for_a_held_force(h):
    """u(t) = u0 + v0 t + (Q − F) t²/(2M), v(t) = v0 + (Q − F) t/M after n steps."""
    Q, M, F = T.Q, T.M, 0.3 * T.Q
    u0, v0 = 1.5e-3, 0.02
    n = 2000
    u, v = u0, v0
    for _ in range(n):
        u, v = wheel_step(u, v, F, Q, M, h)
    t = n * h
    a = (Q - F) / M
    du_ref, v_ref = v0 * t + a * t * t / 2, v0 + a * t
    # displacement error scaled by the total u (rounding of a total): measured ≤ 7.5e-14
    eu, ev = abs(u - u0 - du_ref) / abs(u), abs(v / v_ref - 1)  # velocity measured ≤ 2.3e-14
    assert eu <= 3.8e-13 and ev <= 1.2e-13, f"h = {h}: displacement {eu:.2e}, velocity {ev:.2e}"


class _Stub:
    """A track whose rail follows ``rail(t) -> (w, w')``; records the forces it is given."""

    def __init__(self, w0, static_load, rail):
        self.w0, self.static_load, self.rail, self.forces = w0, static_load, rail, []

    def step(self, t, h, force):
        self.forces.append(force)
        return self.rail(t + h)


class _Roughness:
    def __init__(self, value):
        self.value = value

    def sample(self, t):
        return np.full(np.shape(t), self.value)


@pytest.mark.parametrize("scheme", ["midpoint", "explicit"])
def test_free_fall_after_loss_of_contact(params, scheme):
    """Roughness −1 m: the contact opens at once, F = 0, and the wheel falls under Q alone."""
    w0 = 1.3e-3
    track = _Stub(w0, params.load, lambda t: (w0, 0.0))
    h, n = 1e-5, 3000
    run = simulate(track, params, _Roughness(-1.0), n * h, h, scheme, guard=False)
    t = run.time
    delta0 = (params.load / params.contact_constant) ** (2 / 3)
    du = run.wheel_displacement - (w0 + delta0)
    ref = params.load * t ** 2 / (2 * T.M)
    # u is a total (1.3 mm + the fall): its error scaled by |u|, measured ≤ 1.2e-14
    e_u = np.max(np.abs(du - ref)) / np.max(np.abs(run.wheel_displacement))
    e_v = R.max_rel(run.wheel_velocity[1:], params.load * t[1:] / T.M)  # measured ≤ 4.5e-14
    assert e_u <= 6e-14 and e_v <= 2.2e-13, f"displacement {e_u:.2e}, velocity {e_v:.2e}"
    assert np.all(run.contact_force == 0) and np.all(run.contact_lost == 1)


@pytest.mark.parametrize("scheme", ["midpoint", "explicit"])
def test_constant_contact_force(params, scheme):
    """The stub rail runs ahead of the wheel's closed-form motion under Q − F_c so that the
    compression stays δ_c: the loop then holds F_c = C_c δ_c^1.5 (after the first step, which
    starts from the static state) and the wheel follows the closed form. A wheel integrator
    of the wrong order drifts, and the force with it."""
    Q, M, C = params.load, T.M, params.contact_constant
    F_c = 0.4 * Q
    d_c = (F_c / C) ** (2 / 3)
    delta0 = (Q / C) ** (2 / 3)
    w0 = 1.3e-3
    u0 = w0 + delta0
    h, n = 1e-5, 4000
    a = (Q - F_c) / M  # first step: F = Q (static), so no motion; then F_c from t = h

    def wheel(t):
        s = max(t - h, 0.0)
        return u0 + a * s * s / 2, a * s

    def rail(t):
        u, v = wheel(t)
        return u - d_c, v

    track = _Stub(w0, Q, rail)
    run = simulate(track, params, _Roughness(0.0), n * h, h, scheme, guard=False)
    F = np.array(track.forces)
    e_f = R.max_rel(F[1:], F_c)  # measured ≤ 1.5e-11 (compression: a difference of totals)
    assert abs(F[0] / Q - 1) <= 1e-14 and e_f <= 7.5e-11, f"force off by {e_f:.2e}"
    ref = np.array([wheel(t)[0] for t in run.time])
    e_u = np.max(np.abs(run.wheel_displacement - ref)) / np.max(ref)  # measured ≤ 1.5e-14
    assert e_u <= 7.5e-14, f"displacement off by {e_u:.2e}"
    assert not run.contact_lost.any()
    assert math.isclose(run.wheel_velocity[-1], wheel(n * h)[1], rel_tol=1e-12, abs_tol=0)
