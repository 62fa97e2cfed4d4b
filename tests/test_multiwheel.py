"""Several wheels on one rail: equilibrium, receptance matrix (issue 13 items 1, 2, 6).

Second methods: a finite-difference nonlinear beam under N loads (``reference.py``), a
transfer-matrix receptance with N forces written here, closed-form wave decay.
"""
import numpy as np
import pytest
from scipy.linalg import expm

from railtrack.track.beam import decaying_roots
from railtrack.track.equilibrium import equilibrium_of
from railtrack.errors import ParameterError
from railtrack.frequency.multiwheel import (bogie_equilibrium_of, bogie_receptance, receptance_matrix,
                                  solve_bogie_equilibrium, wheel_positions)
from railtrack.frequency.receptance import foundation_stiffness, rail_receptance, receptance
from reference import companion, fd_equilibrium_line

# (pad, positions m, loads N): the issue's bogie (one merged inner zone), three unequal
# wheels, a middle zone between two wheels, light wheels whose zones appear only together
FD_CASES = [("medium", [0.0, -2.5], 1e5), ("soft", [0.0, -1.9, -4.5], [1e5, 8e4, 1.2e5]),
            ("soft", [0.0, -2.75], 1e5), ("stiff", [0.0, -1.0], 3e4),
            ("medium", [0.0, -3.0], 1e5), ("medium", [1.2], 1e5)]


def fd_solution(params, pad, positions, loads):
    law = params.variant(pad).law
    k1, k2, k3 = law.slopes

    def q(w):
        return law.load(w), np.where(w < law.w12, k1, np.where(w < law.w23, k2, k3))

    x, w = fd_equilibrium_line(q, params.EI, positions, np.broadcast_to(loads, len(positions)))
    z = np.where(w >= law.w23, 0, np.where(w >= law.w12, 1, 2))
    crossings = []
    for i in np.nonzero(np.diff(z))[0]:
        target = law.w23 if min(z[i], z[i + 1]) == 0 else law.w12
        crossings.append(x[i] + (target - w[i]) / (w[i + 1] - w[i]) * (x[i + 1] - x[i]))
    ids = [int(z[0])] + [int(z[i + 1]) for i in np.nonzero(np.diff(z))[0]]
    return x, w, tuple(ids), np.array(crossings)


@pytest.mark.parametrize("pad,positions,loads", FD_CASES)
def test_equilibrium_against_the_finite_difference_beam_under_n_loads(params, pad, positions,
                                                                      loads):
    law = params.variant(pad).law
    eq = solve_bogie_equilibrium(law, params.EI, positions, loads)
    x, w, ids, crossings = fd_solution(params, pad, positions, loads)
    err = np.max(np.abs(eq.w0 / np.interp(positions, x, w) - 1))
    assert err < 9e-6, f"w0 {eq.w0} vs FD: max relative difference {err:.2e}"  # 1.9e-6
    assert eq.zone_ids == ids
    db = np.max(np.abs(eq.boundaries - crossings))
    assert db < 4.5e-6, f"zone boundaries differ from the FD crossings by {db:.2e} m"  # 9e-7
    prof = np.max(np.abs(eq.displacement(x[::40]) - w[::40])) / w.max()
    assert prof < 9e-6, f"profile differs from FD by {prof:.2e} of the peak"  # 1.9e-6
    # the solution meets its own transition conditions exactly
    targets = [law.w23 if min(a, b) == 0 else law.w12 for a, b in zip(ids[:-1], ids[1:])]
    assert np.allclose(eq.displacement(eq.boundaries), targets, rtol=1e-9, atol=0)


def test_the_issues_bogie_merges_the_inner_zones(params):
    """Two 100 kN wheels 2.5 m apart, medium pad: one inner zone spanning both wheels."""
    eq = bogie_equilibrium_of(params, "medium", wheel_positions(2, 2.5))
    segs = eq.segments()
    inner = [s for s in segs if s["zone"] == "inner"]
    assert len(inner) == 1 and inner[0]["start"] < -2.5 and inner[0]["end"] > 0.0
    assert segs[0]["start"] is None and segs[-1]["end"] is None
    assert all(a["end"] == b["start"] for a, b in zip(segs[:-1], segs[1:]))
    assert eq.w0 == pytest.approx([1.309e-3, 1.309e-3], rel=5e-4, abs=0)  # the issue: 1.309 mm
    mid = eq.displacement([-1.25])[0]
    assert eq.law.w23 < mid == pytest.approx(0.81e-3, rel=1e-2, abs=0)  # issue: about 0.81 mm


def test_one_wheel_general_solver_equals_the_single_wheel_solution(params):
    for pad, Q in (("medium", 1e5), ("stiff", 3.58e4), ("soft", 2e4)):
        single = equilibrium_of(params, pad, Q)
        for x0 in (0.0, 3.7):
            eq = solve_bogie_equilibrium(single.law, params.EI, [x0], Q)
            assert eq.w0[0] == pytest.approx(single.w0, rel=1e-12, abs=0)
            ends = np.cumsum(single.active_zones()[1])
            want = np.concatenate([x0 - ends[::-1], x0 + ends])
            assert np.allclose(eq.boundaries, want, rtol=0, atol=1e-11)
        # and the public one-wheel path gives today's numbers to the last digit
        eq = bogie_equilibrium_of(params, pad, [0.0], Q)
        assert eq.w0[0] == single.w0
        assert len(eq.segments()) == 2 * single.n_active - 1


def test_loads_beyond_the_limit_and_bad_positions(params):
    with pytest.raises(ParameterError, match="applicability limit"):
        bogie_equilibrium_of(params, "soft", [0.0, -0.6], 2e5)
    for args, msg in (((0, 2.5), "--wheels must be an integer >= 1"),
                      ((2, None), "--wheels 2 needs --spacing"),
                      ((2, -1.0), "--spacing must be finite and > 0"),
                      ((None, None, ["0", "0"]), "distinct"),
                      ((2, 1.0, ["0"]), "either --positions or --wheels"),
                      ((None, None, ["0", "x"]), "wheel position must be a number")):
        with pytest.raises(ParameterError, match=msg):
            wheel_positions(*args)


# --- receptance matrix --------------------------------------------------------------------

def tm_receptance_matrix(lams, nodes, wheel_nodes, EI):
    """Transfer matrices, one frequency: ``lams`` per interval between sorted ``nodes``;
    a unit force at each wheel node in turn; returns α (N, N)."""
    def tails(lam, left):
        ev, vec = np.linalg.eig(companion(lam))
        if left:  # decaying towards -inf: Re > 0 (on the axis the outgoing exp(+ikx))
            key = -ev.real - 1e-9 * np.abs(ev) * (ev.imag > 0)
        else:
            key = ev.real - 1e-9 * np.abs(ev) * (ev.imag < 0)
        return vec[:, np.argsort(key)[:2]]

    YL, YR = tails(lams[0], True), tails(lams[-1], False)
    Ts = [expm(companion(lams[i + 1]) * (nodes[i + 1] - nodes[i])) for i in range(len(nodes) - 1)]
    N = len(wheel_nodes)
    alpha = np.zeros((N, N), dtype=complex)
    for k, nk in enumerate(wheel_nodes):
        Y, yp = YL.copy(), np.zeros(4, dtype=complex)
        at = {}
        for i in range(len(nodes)):
            at[i] = (Y[0].copy(), yp[0])
            if i == nk:
                yp[3] += 1.0 / EI
            if i + 1 < len(nodes):
                Y, yp = Ts[i] @ Y, Ts[i] @ yp
        ab = np.linalg.solve(np.hstack([Y, -YR]), -yp)
        for j, nj in enumerate(wheel_nodes):
            row, part = at[nj]
            alpha[j, k] = row @ ab[:2] + part
    return alpha


def tm_for(params, eq, f, pf, bf):
    nodes = np.concatenate([eq.boundaries, eq.positions])
    tag = np.concatenate([np.full(eq.boundaries.size, -1), np.arange(eq.positions.size)])
    order = np.argsort(nodes)
    nodes, tag = nodes[order], tag[order]
    layers = eq.layers()
    seg = [0] + list(np.cumsum(tag < 0))
    wheel_nodes = [int(np.nonzero(tag == j)[0][0]) for j in range(eq.positions.size)]
    om = 2 * np.pi * f
    lams = [(params.m * om ** 2 - foundation_stiffness(om, *layers[s], params.ms, pf, bf))
            / params.EI for s in seg]
    growth = np.exp(sum(np.max(np.abs((complex(lam) ** 0.25 * np.array([1, 1j])).real))
                        * (b - a) for lam, a, b in zip(lams[1:-1], nodes[:-1], nodes[1:])))
    return tm_receptance_matrix(lams, nodes, wheel_nodes, params.EI), growth


@pytest.mark.parametrize("law", ["hysteretic", "causal", "viscous", "undamped"])
@pytest.mark.parametrize("pad,positions,loads", [FD_CASES[0], FD_CASES[1], FD_CASES[3]])
def test_receptance_matrix_against_transfer_matrices_with_n_forces(params, law, pad, positions,
                                                                   loads):
    eq = solve_bogie_equilibrium(params.variant(pad).law, params.EI, positions, loads)
    f = np.geomspace(3, 1000, 16)
    if law == "undamped":
        f = f[np.abs(f - 242.68) > 3]  # the sleeper anti-resonance pole of s(ω)
    r = bogie_receptance(params, pad, f, positions, law, equilibrium=eq)
    worst = 0.0
    for i, fi in enumerate(f):
        ref, growth = tm_for(params, eq, fi, r.pad_factor[i], r.ballast_factor[i])
        # shooting loses the digits its growing waves gain across the finite segments:
        # allowed 1e-12 + 1e-15 x growth (measured up to 1.9e-16 x growth, 4e-11 at least)
        err = np.max(np.abs(r.alpha[i] - ref)) / np.max(np.abs(ref))
        worst = max(worst, err / (1e-12 + 1e-15 * growth))
    assert worst < 1, f"difference {worst:.2f} x the transfer matrices' accuracy"


@pytest.mark.parametrize("law", ["hysteretic", "causal", "viscous", "undamped"])
def test_receptance_matrix_is_reciprocal(params, law):
    pad, positions, loads = FD_CASES[1]  # three unequal wheels: no mirror symmetry
    f = np.geomspace(2, 3000, 400)
    f = f[np.abs(f - 242.68) > 1]
    a = bogie_receptance(params, pad, f, positions, law, load=None,
                         equilibrium=solve_bogie_equilibrium(params.variant(pad).law,
                                                             params.EI, positions, loads)).alpha
    asym = np.max(np.abs(a - np.swapaxes(a, 1, 2)) / np.abs(a).max(axis=(1, 2))[:, None, None])
    assert asym < 5e-15, f"max |α_jk - α_kj| = {asym:.2e} of the largest entry"  # 1.5e-15
    if law != "undamped":  # passive: the point receptances dissipate
        assert np.all(np.diagonal(a, axis1=1, axis2=2).imag <= 0)


@pytest.mark.parametrize("law", ["hysteretic", "causal", "viscous", "undamped"])
def test_one_wheel_matrix_equals_todays_receptance(params, law):
    eq1 = equilibrium_of(params, "medium")
    zones, lengths = eq1.active_zones()
    f = np.geomspace(1, 5000, 500)
    f = f[np.abs(f - 242.68) > 1]
    pd, bd = params.layer_damping("medium")
    pf, bf = pd.factor(law, 2 * np.pi * f), bd.factor(law, 2 * np.pi * f)
    today = receptance(f, params.EI, params.m, params.ms, zones, lengths, pf, bf)
    eq = bogie_equilibrium_of(params, "medium", [0.7])
    general = receptance_matrix(f, params.EI, params.m, params.ms, eq.layers(), eq.boundaries,
                                eq.positions, pf, bf)[:, 0, 0]
    err = np.max(np.abs(general / today - 1))
    assert err < 1e-13, f"max relative difference {err:.2e}"  # measured 3.5e-14
    assert np.array_equal(bogie_receptance(params, "medium", f, [0.0], law).alpha[:, 0, 0],
                          rail_receptance(params, "medium", f, law).alpha)


def test_far_apart_wheels_decouple(params):
    """Between wheels 30 and 40 m apart the transfer receptance decays as the outer zone's
    slowest wave, exp(r 10 m), up to the neglected waves (the faster one, and the echo
    between the wheels' zones), and where it has died out the point receptance is the
    single wheel's. (Above ~200 Hz the hysteretic track carries waves tens of metres.)"""
    f = np.geomspace(6, 700, 60)
    pd, bd = params.layer_damping("medium")
    single = rail_receptance(params, "medium", f).alpha
    a30 = bogie_receptance(params, "medium", f, [0.0, -30.0]).alpha
    a40 = bogie_receptance(params, "medium", f, [0.0, -40.0]).alpha
    om = 2 * np.pi * f
    kp, kb = params.variant("medium").law.zone_layers()[2]
    s = foundation_stiffness(om, kp, kb, params.ms, 1 + 1j * pd.eta, 1 + 1j * bd.eta)
    r = decaying_roots((params.m * om ** 2 - s) / params.EI)
    i = np.arange(f.size)
    slow, fast = r[i, np.argmax(r.real, axis=-1)], r[i, np.argmin(r.real, axis=-1)]
    neglected = np.exp((fast.real - slow.real) * 30.0) + np.exp(2 * slow.real * 30.0)
    err = np.abs(a40[:, 0, 1] / a30[:, 0, 1] / np.exp(slow * 10.0) - 1)
    worst = np.max(err / (3 * neglected + 1e-11))
    assert worst < 1, f"decay vs exp(r 10 m): {worst:.2f} x the bound"  # err <= 1.3 x neglected
    assert np.sum(neglected < 1e-6) > 15  # the law is checked tightly over 50-200 Hz
    tiny = np.abs(a40[:, 0, 1] / single) < 1e-6
    assert tiny.sum() > 30
    dev = np.max(np.abs(a40[tiny, 0, 0] / single[tiny] - 1))
    assert dev < 1e-12, f"decoupled point receptance vs the single wheel's: {dev:.2e}"  # 1.9e-13


@pytest.mark.parametrize("argv,needle", [
    (["--positions", "0,-1e6"], "the wheels span 1e+06 m; at most 60 m"),
    (["--wheels", "17", "--spacing", "1"], "at most 16 wheels on one rail, got 17"),
])
def test_layouts_too_large_to_compute_are_refused(capsys, argv, needle):
    # review: --positions 0,-1e6 allocated 3 GB and was killed; --wheels had no bound
    from railtrack.cli import main
    code = main(["spectrum", "--pad", "medium", *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("railtrack: error: ") and needle in err, err
    assert len(err.strip().splitlines()) == 1, err
