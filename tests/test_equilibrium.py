"""Static equilibrium: closed forms, a finite-difference nonlinear beam, light loads, errors."""
import numpy as np
import pytest
from scipy.optimize import brentq

from railtrack.characteristics import Bilinear
from railtrack.equilibrium import equilibrium_of, solve_equilibrium
from railtrack.equivalent import TrilinearLaw
from railtrack.errors import ConvergenceError, ParameterError
from reference import fd_equilibrium

EI = 6.38043e6


def test_linear_foundation_gives_the_closed_form_deflection():
    """All slopes equal: w0 = Q/(8 EI β³), and l1, l1+l2 where w(x) crosses w23, w12."""
    k_support = 4.0e7
    law = TrilinearLaw(Bilinear(2 * k_support, 2 * k_support, 1e-4),
                       Bilinear(2 * k_support, 2 * k_support, 3e-4), 0.577)
    k = law.slopes[0]
    assert law.slopes == pytest.approx((k, k, k))
    beta = (k / (4 * EI)) ** 0.25
    Q = 1e5
    eq = solve_equilibrium(law, EI, Q)
    assert eq.w0 == pytest.approx(Q / (8 * EI * beta ** 3), rel=1e-10)

    def w(x):
        return Q * beta / (2 * k) * np.exp(-beta * x) * (np.cos(beta * x) + np.sin(beta * x))

    assert eq.l1 == pytest.approx(brentq(lambda x: w(x) - law.w23, 0, 2 / beta), rel=1e-8)
    assert eq.l1 + eq.l2 == pytest.approx(brentq(lambda x: w(x) - law.w12, 0, 2 / beta),
                                          rel=1e-8)


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
def test_against_finite_difference_nonlinear_beam(params, pad):
    eq = equilibrium_of(params, pad)
    law = eq.law
    k1, k2, k3 = law.slopes

    def q(w):
        return law.load(w), np.where(w < law.w12, k1, np.where(w < law.w23, k2, k3))

    x, w = fd_equilibrium(q, params.EI, params.load)
    assert eq.w0 == pytest.approx(w[0], rel=5e-3)
    assert eq.l1 == pytest.approx(np.interp(-law.w23, -w, x), rel=2e-2)
    assert eq.l1 + eq.l2 == pytest.approx(np.interp(-law.w12, -w, x), rel=2e-2)
    # and the analytical profile matches the FD profile everywhere
    assert np.allclose(eq.displacement(x[::200]), w[::200], atol=1e-3 * w[0])


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
def test_profile_meets_the_transition_conditions(params, pad):
    eq = equilibrium_of(params, pad)
    assert eq.n_active == 3
    assert eq.displacement([eq.l1])[0] == pytest.approx(eq.law.w23, rel=1e-8)
    assert eq.displacement([eq.l1 + eq.l2])[0] == pytest.approx(eq.law.w12, rel=1e-8)
    eps = 1e-7
    for xb in (eq.l1, eq.l1 + eq.l2):  # slope continuous across the zone boundaries
        left = (eq.displacement([xb - eps]) - eq.displacement([xb - 2 * eps]))[0] / eps
        right = (eq.displacement([xb + 2 * eps]) - eq.displacement([xb + eps]))[0] / eps
        assert left == pytest.approx(right, rel=1e-4)


def test_light_loads_remove_zones(params):
    law = params.variant("stiff").law  # stiff: the widest middle range
    beta1 = (law.slopes[0] / (4 * params.EI)) ** 0.25
    Q1 = 0.5 * law.w12 * 8 * params.EI * beta1 ** 3  # w0 = w12 / 2 on the soft foundation
    eq = solve_equilibrium(law, params.EI, Q1)
    assert (eq.n_active, eq.l1, eq.l2) == (1, 0.0, 0.0)
    assert eq.w0 == pytest.approx(law.w12 / 2, rel=1e-10)
    # a load putting w0 between w12 and w23: two zones, inner one absent
    loads = np.linspace(Q1, 7e4, 150)
    two = [Q for Q in loads if solve_equilibrium(law, params.EI, Q).n_active == 2]
    assert two, "some load must give exactly two zones"
    eq2 = solve_equilibrium(law, params.EI, two[0])
    assert law.w12 < eq2.w0 <= law.w23 and eq2.l1 == 0.0 and eq2.l2 > 0
    assert eq2.displacement([eq2.l2])[0] == pytest.approx(law.w12, rel=1e-8)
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
