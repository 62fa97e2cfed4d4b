"""Static equilibrium (docs/model.md sections 3, 8): closed forms, a finite-difference
nonlinear beam on the reference's own trilinear law, light loads, errors."""
import numpy as np
import pytest
from scipy.optimize import brentq

from railtrack.track.characteristics import Bilinear
from railtrack.track.equilibrium import equilibrium_of, solve_equilibrium
from railtrack.track.equivalent import TrilinearLaw
from railtrack.errors import ConvergenceError, ParameterError
import reference as R
from reference import fd_equilibrium, max_rel

P = R.read_toml()
T = R.Track(P)

EI = 6.38043e6


def test_linear_foundation_gives_the_closed_form_deflection():
    """All slopes equal: w0 = Q/(8 EI β³), and l1, l1+l2 where w(x) crosses w23, w12."""
    k_support = 4.0e7
    law = TrilinearLaw(Bilinear(2 * k_support, 2 * k_support, 1e-4),
                       Bilinear(2 * k_support, 2 * k_support, 3e-4), 0.577)
    k = law.slopes[0]
    assert max_rel(law.slopes, [k, k, k]) <= 1e-15, law.slopes
    beta = (k / (4 * EI)) ** 0.25
    Q = 1e5
    eq = solve_equilibrium(law, EI, Q)
    e0 = abs(eq.w0 / (Q / (8 * EI * beta ** 3)) - 1)  # measured 2e-16
    assert e0 <= 1e-13, f"w0 off by {e0:.2e}"

    def w(x):
        return Q * beta / (2 * k) * np.exp(-beta * x) * (np.cos(beta * x) + np.sin(beta * x))

    l1 = brentq(lambda x: w(x) - law.w23, 0, 2 / beta, xtol=1e-15)
    l12 = brentq(lambda x: w(x) - law.w12, 0, 2 / beta, xtol=1e-15)
    e1, e2 = abs(eq.l1 / l1 - 1), abs((eq.l1 + eq.l2) / l12 - 1)  # measured 6e-16, 0
    assert e1 <= 1e-11 and e2 <= 1e-11, f"l1 off by {e1:.2e}, l1 + l2 by {e2:.2e}"
    x = np.linspace(0, 5, 50)
    ep = max_rel(eq.displacement(x), w(x))  # measured 1.3e-13
    assert ep <= 1e-12, f"profile off by {ep:.2e}"


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
def test_against_finite_difference_nonlinear_beam(params, pad):
    """Newton on the zone lengths against Newton on a finite-difference beam (h = 2.5 mm) on
    the reference's trilinear law; the FD error is O(h²), about 1.7e-6 of w0."""
    eq = equilibrium_of(params, pad)
    law = R.trilinear(P, pad)

    def q(w):
        return R.trilinear_load(law, w), np.where(
            w < law["w12"], law["k1"], np.where(w < law["w23"], law["k2"], law["k3"]))

    x, w = fd_equilibrium(q, T.EI, T.Q)
    e0 = abs(eq.w0 / w[0] - 1)  # measured ≤ 1.8e-6
    e1 = abs(eq.l1 / np.interp(-law["w23"], -w, x) - 1)  # measured ≤ 7.9e-7
    e2 = abs((eq.l1 + eq.l2) / np.interp(-law["w12"], -w, x) - 1)  # measured ≤ 7.9e-7
    assert e0 <= 9e-6, f"w0 {eq.w0} vs FD {w[0]} ({e0:.2e})"
    assert e1 <= 4e-6 and e2 <= 4e-6, f"l1 off by {e1:.2e}, l1 + l2 by {e2:.2e}"
    # and the analytical profile matches the FD profile everywhere (0 to 15 m)
    ep = np.max(np.abs(eq.displacement(x[::200]) - w[::200])) / w[0]  # measured ≤ 1.8e-6
    assert ep <= 9e-6, f"profile off by {ep:.2e} of w0"


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
def test_profile_meets_the_transition_conditions(params, pad):
    eq = equilibrium_of(params, pad)
    law = R.trilinear(P, pad)
    assert eq.n_active == 3
    e23 = abs(eq.displacement([eq.l1])[0] / law["w23"] - 1)  # measured ≤ 2.1e-9
    e12 = abs(eq.displacement([eq.l1 + eq.l2])[0] / law["w12"] - 1)  # measured ≤ 3.7e-9
    assert e23 <= 2e-8 and e12 <= 2e-8, f"w(l1) off by {e23:.2e}, w(l1 + l2) by {e12:.2e}"
    eps = 1e-7
    for xb in (eq.l1, eq.l1 + eq.l2):  # slope continuous across the zone boundaries
        left = (eq.displacement([xb - eps]) - eq.displacement([xb - 2 * eps]))[0] / eps
        right = (eq.displacement([xb + 2 * eps]) - eq.displacement([xb + eps]))[0] / eps
        # one-sided differences 2ε apart: measured ≤ 1.5e-7 (a kink would give O(1))
        assert abs(left / right - 1) <= 7.5e-7, (xb, left, right)


def test_light_loads_remove_zones(params):
    law = params.variant("stiff").law  # stiff: the widest middle range
    beta1 = (law.slopes[0] / (4 * params.EI)) ** 0.25
    Q1 = 0.5 * law.w12 * 8 * params.EI * beta1 ** 3  # w0 = w12 / 2 on the soft foundation
    eq = solve_equilibrium(law, params.EI, Q1)
    assert (eq.n_active, eq.l1, eq.l2) == (1, 0.0, 0.0)
    assert abs(eq.w0 / (law.w12 / 2) - 1) <= 1e-13, eq.w0  # closed form, measured 2e-16
    # a load putting w0 between w12 and w23: two zones, inner one absent
    loads = np.linspace(Q1, 7e4, 150)
    two = [Q for Q in loads if solve_equilibrium(law, params.EI, Q).n_active == 2]
    assert two, "some load must give exactly two zones"
    eq2 = solve_equilibrium(law, params.EI, two[0])
    assert law.w12 < eq2.w0 <= law.w23 and eq2.l1 == 0.0 and eq2.l2 > 0
    e12 = abs(eq2.displacement([eq2.l2])[0] / law.w12 - 1)
    assert e12 <= 5e-10, f"w(l2) off by {e12:.2e}"  # measured 1.0e-10 (Newton tol 1e-10)
    # w0 is continuous and increasing through the zone changes
    w0 = np.array([solve_equilibrium(law, params.EI, Q).w0 for Q in loads])
    assert np.all(np.diff(w0) > 0)


def test_load_beyond_the_applicability_limit_is_an_error(params):
    with pytest.raises(ParameterError, match="applicability limit"):
        equilibrium_of(params, "soft", 4e5)


def test_bad_load_and_non_convergence(params):
    law = params.variant("medium").law
    with pytest.raises(ParameterError, match="load"):
        solve_equilibrium(law, params.EI, -5.0)
    with pytest.raises(ConvergenceError, match="did not converge"):
        solve_equilibrium(law, params.EI, 1e5, tol=1e-30, max_iter=2)
