"""MIMO state-space fit of a receptance matrix and its exact matrix passivity test (issue 13 item 3).

Known systems: a damped two-mass chain (passive, rational, its poles from the quadratic
eigenvalue problem) and the same with a lightly damped indefinite resonance added (a
violation band far narrower than any sampling grid).
"""
import numpy as np
import pytest

from railtrack.statespace.mimo import (MatrixStateSpace, enforce_matrix_passivity, fit_receptance_matrix,
                            hermitian_part_min, matrix_passivity, vector_fit_matrix)
from railtrack.frequency.multiwheel import bogie_equilibrium_of, bogie_receptance

M = np.diag([2.0, 3.0])
K = np.array([[7e4, -2e4], [-2e4, 1e5]])
CD = np.array([[40.0, -10.0], [-10.0, 30.0]])  # positive definite: passive


def chain_receptance(s):
    """``(M s² + C s + K)^-1``: displacements per force of the two masses, (n, 2, 2)."""
    s = np.asarray(s)[:, None, None]
    return np.linalg.inv(M * s ** 2 + CD * s + K)


def chain_state_space():
    Z, eye = np.zeros((2, 2)), np.eye(2)
    A = np.block([[Z, eye], [-np.linalg.solve(M, K), -np.linalg.solve(M, CD)]])
    B = np.vstack([Z, np.linalg.inv(M)])
    C = np.hstack([eye, Z])
    return A, B, C


def test_fit_recovers_a_known_passive_mimo_system():
    f = np.geomspace(1, 200, 300)
    s = 2j * np.pi * f
    H = chain_receptance(s)
    fit = vector_fit_matrix(s, H, 2)
    A, _, _ = chain_state_space()
    want = np.sort_complex(np.linalg.eigvals(A))
    got = np.sort_complex(fit.poles)[::2]  # each pole once per input
    perr = np.max(np.abs(got / want - 1))
    assert perr < 1.5e-15, f"poles differ by {perr:.2e} (relative)"  # measured 2.9e-16
    check = np.geomspace(0.5, 1000, 2001)
    ref = chain_receptance(2j * np.pi * check)
    err = np.max(np.abs(fit.freqresp(check) - ref)) / np.max(np.abs(ref))
    assert err < 3e-14, f"response error {err:.2e} of the largest entry"  # measured 6.3e-15
    assert np.allclose(fit.C.reshape(2, -1, 2), np.swapaxes(fit.C.reshape(2, -1, 2), 0, 2),
                       rtol=0, atol=1e-12 * np.abs(fit.C).max())  # symmetric residues
    static = np.max(np.abs(fit.static_gain - np.linalg.inv(K))) / np.abs(np.linalg.inv(K)).max()
    assert static < 7e-15, f"static gain vs K^-1: {static:.2e}"  # measured 1.5e-15
    again = type(fit).from_dict(fit.to_dict())
    assert np.array_equal(again.freqresp(check), fit.freqresp(check))
    chk = matrix_passivity(fit)
    assert chk.passive and chk.violations == [] and chk.margin > 0


def with_indefinite_resonance(zeta):
    """The chain plus a resonance at 60 Hz of damping ``zeta`` with a negative residue
    on entry (2, 2), lowering ``Y22 + Y22*`` there by 10 times the chain's value."""
    A0, B0, C0 = chain_state_space()
    w0 = 2 * np.pi * 60.0
    passive = MatrixStateSpace(A0, B0, C0)
    h = hermitian_part_min(passive, [w0])[0]
    eps = 10 * h * zeta / w0  # the added term lowers Y22 + Y22* by eps w0 / zeta = 10 h
    A1 = np.array([[0.0, 1.0], [-w0 ** 2, -2 * zeta * w0]])
    B1 = np.array([[0.0, 0.0], [0.0, 1.0]])
    C1 = np.array([[0.0, 0.0], [-eps * w0 ** 2, 0.0]])
    ss = MatrixStateSpace(np.block([[A0, np.zeros((4, 2))], [np.zeros((2, 4)), A1]]),
                          np.vstack([B0, B1]), np.hstack([C0, C1]))
    return ss, passive, w0


def test_exact_test_finds_a_violation_between_samples():
    """An indefinite resonance of damping 1e-5 at 60 Hz makes Y + Y^H indefinite over
    a band ~2e-5 wide in relative frequency: every sample of a 1 % grid misses it."""
    ss, passive, w0 = with_indefinite_resonance(1e-5)
    sampled = hermitian_part_min(ss, 2 * np.pi * np.geomspace(1, 1000, 700))
    assert np.all(sampled > 0)  # a sampled check calls it passive
    chk = matrix_passivity(ss)
    assert not chk.passive
    (lo, hi), = chk.violations
    assert lo < w0 < hi and (hi - lo) / w0 < 1e-4
    assert hermitian_part_min(ss, [w0])[0] < 0
    # the band edges are where the smallest eigenvalue crosses zero
    for edge in (lo, hi):
        inside, outside = (edge + (w0 - edge) * 1e-3), (edge - (w0 - edge) * 1e-3)
        assert hermitian_part_min(ss, [inside])[0] < 0 < hermitian_part_min(ss, [outside])[0]
    assert matrix_passivity(passive).passive


@pytest.mark.parametrize("zeta", [1e-5, 1e-3, 1e-2])
def test_enforcement_makes_it_passive_with_no_more_change_than_needed(zeta):
    """The chain itself is a feasible repair (zero the added outputs), so the least
    weighted change cannot exceed the non-passive model's distance from it."""
    ss, passive, _ = with_indefinite_resonance(zeta)
    assert not matrix_passivity(ss).passive
    s = 2j * np.pi * np.geomspace(1, 200, 300)
    w = 1 / np.abs(passive(s)).max(axis=(1, 2))
    fixed = enforce_matrix_passivity(ss, s, w)
    assert matrix_passivity(fixed).passive
    assert np.all(hermitian_part_min(fixed, 2 * np.pi * np.geomspace(0.1, 1e4, 20000)) >= 0)

    def dist(a, b):
        return np.sum(w[:, None, None] ** 2 * np.abs(a(s) - b(s)) ** 2)

    assert dist(fixed, ss) <= dist(passive, ss) * (1 + 1e-6)
    assert np.array_equal(fixed.A, ss.A) and np.array_equal(fixed.B, ss.B)


@pytest.mark.parametrize("positions", [[0.0, -2.5]])
def test_bogie_receptance_matrix_fit(params, positions):
    """Common poles, stable, within 0.5 % of the largest entry over 6-700 Hz, passive."""
    eq = bogie_equilibrium_of(params, "medium", positions)

    def alpha(f):
        return bogie_receptance(params, "medium", f, positions, "causal", equilibrium=eq).alpha

    fit = fit_receptance_matrix(alpha)
    assert np.all(fit.model.poles.real < 0)
    assert fit.max_rel_error_6_700 <= 0.005 and fit.static_rel_error <= 0.005
    f = np.linspace(6, 700, 1500)  # an independent grid
    ref = alpha(f)
    err = np.max(np.abs(fit.model.freqresp(f) - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2)))
    assert err <= 0.005, f"max error {err:.2e} of the largest entry"  # measured 1.2e-3
    assert fit.passivity.passive and not fit.enforced
    dense = hermitian_part_min(fit.model, 2 * np.pi * np.geomspace(0.1, 1e5, 20000))
    assert np.all(dense >= 0)
