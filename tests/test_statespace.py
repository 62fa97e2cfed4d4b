"""State-space fits (docs/model.md section 7): a known rational function recovered, accuracy
against the analytical FRF, committed fits equal to fresh ones, passivity, closed loop, ZOH."""
import json

import numpy as np
import pytest
from scipy.signal import cont2discrete

from railtrack.cli import main
from railtrack.errors import StaleFitError
from railtrack.statespace.fits import load_fit, make_fit, model_of
from railtrack.track.hertz import contact_stiffness
from railtrack.frequency.interaction import track_frfs, wheel_rail_frfs
from railtrack.frequency.receptance import rail_receptance
from railtrack.statespace.siso import (StateSpace, closed_loop_matrix, enforce_passivity,
                                  passivity, vector_fit, zoh)
from railtrack.track.parameters import load_parameters
import reference as R

PADS = ("soft", "medium", "stiff")
# measured max relative errors of the committed fits against the analytical causal receptance
# (600 log-spaced frequencies): 6–700 Hz, 1–5000 Hz, static gain; tolerances are 1.5× these
# (well inside the fit targets 0.5 %, 2 %, 0.5 %), so a fit that got worse fails
MEASURED = {"soft": (1.79e-3, 6.11e-3, 3.2e-6), "medium": (2.09e-3, 9.32e-3, 7.34e-5),
            "stiff": (5.7e-4, 1.98e-3, 4.1e-6)}
COUPLED = {"soft": 1.80e-3, "medium": 2.57e-3, "stiff": 6.7e-4}


def test_vector_fit_recovers_a_known_rational_function():
    """Three damped pole pairs and a real pole with given residues, sampled on 1–5000 Hz:
    the fit returns those poles and residues and the function on 0.1 Hz – 100 kHz."""
    w0 = 2 * np.pi * np.array([40.0, 250.0, 900.0])
    zeta = np.array([0.3, 0.1, 0.05])
    p = -zeta * w0 + 1j * w0 * np.sqrt(1 - zeta ** 2)
    r = np.array([2e-6 + 1e-6j, -5e-7 + 3e-7j, 1e-7 - 2e-7j]) * w0
    p_real, r_real = -2 * np.pi * 3000.0, 1e-9 * 2 * np.pi * 3000.0
    poles = np.concatenate([p, p.conj(), [p_real]])
    residues = np.concatenate([r, r.conj(), [r_real]])

    def H(s):
        return (residues / (np.asarray(s)[..., None] - poles)).sum(-1)

    s = 2j * np.pi * np.geomspace(1, 5000, 400)
    ss = vector_fit(s, H(s), 3, n_real=1)
    f = np.geomspace(0.1, 1e5, 5000)
    e_h = R.max_rel(ss.freqresp(f), H(2j * np.pi * f))  # measured 9.4e-15
    assert e_h <= 5e-13, f"response off by {e_h:.2e}"
    lam, V = np.linalg.eig(ss.A)
    res = (ss.C @ V) * np.linalg.solve(V, ss.B)
    for pk, rk in zip(poles, residues):
        i = np.argmin(np.abs(lam - pk))
        ep, er = abs(lam[i] / pk - 1), abs(res[i] / rk - 1)  # measured ≤ 6.8e-14, 7.1e-14
        assert ep <= 3.5e-12 and er <= 3.5e-12, f"pole {pk}: {ep:.2e}, residue {er:.2e}"


@pytest.fixture(scope="module")
def stored(params):
    return {pad: load_fit(params, pad) for pad in PADS}


@pytest.mark.parametrize("pad", PADS)
def test_fit_matches_the_cli_receptance(capsys, stored, pad):
    """Regression against the analytical FRF at 600 log-spaced frequencies."""
    assert main(["receptance", "--pad", pad, "--damping", "causal", "--fmin", "1", "--fmax",
                 "5000", "--n", "600", "--log", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    f = np.array(doc["f"])
    ref = np.array(doc["real"]) + 1j * np.array(doc["imag"])
    rel = np.abs(model_of(stored[pad]).freqresp(f) / ref - 1)
    core = (f >= 6) & (f <= 700)
    m_core, m_band, m_static = MEASURED[pad]
    assert rel[core].max() <= 1.5 * m_core, f"6-700 Hz: max error {rel[core].max():.3e}"
    assert rel.max() <= 1.5 * m_band, f"1-5000 Hz: max error {rel.max():.3e}"
    assert stored[pad]["max_rel_error_6_700"] <= 0.005
    static = model_of(stored[pad]).static_gain
    a0 = rail_receptance(load_parameters(), pad, [1e-4], "causal").alpha[0].real
    assert abs(static / a0 - 1) <= 1.5 * m_static, f"static gain off by {static / a0 - 1:.2e}"


@pytest.mark.parametrize("pad", PADS)
def test_coupled_frfs_with_the_fit(params, stored, pad):
    f = np.geomspace(6, 700, 300)
    ref = track_frfs(params, pad, f, "causal")
    k_H = float(contact_stiffness(params.contact_constant, params.load))
    fit = wheel_rail_frfs(f, model_of(stored[pad]).freqresp(f), params.wheel_mass, k_H, 0.0)
    for name in ("contact_force", "wheel_displacement", "rail_displacement"):
        err = np.max(np.abs(getattr(fit, name) / getattr(ref, name) - 1))
        # measured (largest of the three FRFs) 1.80e-3, 2.57e-3, 6.7e-4 for soft, medium, stiff
        assert err <= 1.5 * COUPLED[pad], f"{name}: max error {err:.3e}"


@pytest.mark.parametrize("pad", PADS)
def test_committed_fit_equals_a_fresh_fit(params, stored, pad):
    fit, eq = make_fit(params, pad)
    f = np.geomspace(1, 5000, 400)
    old = model_of(stored[pad]).freqresp(f)
    err = R.max_rel(fit.model.freqresp(f), old)  # measured ≤ 4.7e-9
    assert err <= 2.5e-8, f"fresh fit differs from the committed one by {err:.2e}"
    assert stored[pad]["order"] == fit.model.order
    e_w = abs(stored[pad]["static_deflection"] / eq.w0 - 1)  # measured ≤ 2.3e-11
    assert e_w <= 1.2e-10, f"static deflection differs by {e_w:.2e}"


@pytest.mark.parametrize("pad", PADS)
def test_stable_passive_and_closed_loop_stable(params, stored, pad):
    ss = model_of(stored[pad])
    assert np.all(ss.poles.real < 0)
    chk = passivity(ss)
    assert chk.passive and stored[pad]["passive"]
    # Re Y(iω) >= 0 on a very dense grid as well
    w = 2 * np.pi * np.geomspace(1e-3, 1e5, 200_000)
    assert np.all(-w * ss(1j * w).imag >= -1e-12 * np.max(np.abs(w * ss(1j * w))))
    k_H = float(contact_stiffness(params.contact_constant, params.load))
    ev = np.linalg.eigvals(closed_loop_matrix(ss, params.wheel_mass, k_H))
    assert np.all(ev.real < 0)


def _active_resonance(ss, f0=300.0, zeta=0.005, gain=0.002):
    """Append a negative-compliance resonance: a narrow band with Im α > 0 near f0."""
    w0 = 2 * np.pi * f0
    sigma, wd = -zeta * w0, w0 * np.sqrt(1 - zeta ** 2)
    k = -gain * ss.static_gain * w0 ** 2  # term k/(s² + 2ζω0 s + ω0²)
    n = ss.order
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = ss.A
    A[n:, n:] = [[sigma, wd], [-wd, sigma]]
    # block with B = (2, 0), C = (a, b) is (2a(s-σ) - 2b ω_d)/((s-σ)² + ω_d²): a = 0
    return StateSpace(A, np.concatenate([ss.B, [2.0, 0.0]]),
                      np.concatenate([ss.C, [0.0, -k / (2 * wd)]]), 0.0)


def test_a_narrow_violation_is_found_and_repaired(params, stored):
    ss = model_of(stored["medium"])
    bad = _active_resonance(ss)
    w = 2 * np.pi * np.geomspace(1, 5000, 60)  # a coarse sampled check misses it ...
    assert np.all(-w * bad(1j * w).imag >= 0)
    chk = passivity(bad)  # ... the exact check does not
    assert not chk.passive
    lo, hi = chk.violations[0]
    assert lo / (2 * np.pi) < 300 < hi / (2 * np.pi)
    # second method: the sign changes of Re Y(iω) on a dense grid, refined by brentq
    from scipy.optimize import brentq

    def re_y(om):
        return -om * bad(1j * np.atleast_1d(om)).imag

    om = 2 * np.pi * np.linspace(280, 320, 40001)
    y = re_y(om)
    k = np.nonzero(np.sign(y[1:]) != np.sign(y[:-1]))[0]
    roots = [brentq(lambda x: re_y(x)[0], om[i], om[i + 1], xtol=1e-12) for i in k]
    assert len(roots) == 2, roots
    e_c = max(abs(lo / roots[0] - 1), abs(hi / roots[1] - 1))  # measured 2.8e-13
    assert e_c <= 1.4e-12, f"violation band edges off by {e_c:.2e}: {(lo, hi)} vs {roots}"
    f = np.geomspace(1, 5000, 500)
    s = 2j * np.pi * f
    H = ss.freqresp(f)
    fixed = enforce_passivity(bad, s, H, 1 / np.abs(H))
    assert passivity(fixed).passive
    # the repair moves the response little away from the defect
    away = (f < 200) | (f > 450)
    moved = np.max(np.abs(fixed.freqresp(f[away]) / H[away] - 1))  # measured 1.2e-2
    assert moved <= 0.05, f"repair moved the response by {moved:.2e} away from the defect"


def test_zoh_is_exact(stored):
    ss = model_of(stored["soft"])
    h = 1e-5
    Phi, Gam = zoh(ss, h)
    Ad, Bd, *_ = cont2discrete((ss.A, ss.B[:, None], ss.C[None, :], 0.0), h, method="zoh")
    e_p = np.max(np.abs(Phi - Ad)) / np.max(np.abs(Ad))  # measured 0 (same Padé expm)
    e_g = R.max_rel(Gam, Bd[:, 0])  # measured 0
    assert e_p <= 1e-13 and e_g <= 1e-12, (e_p, e_g)
    # a held unit force: after many steps the displacement is the static gain
    x = np.zeros(ss.order)
    Phi_big, Gam_big = zoh(ss, 5.0)
    for _ in range(200):
        x = Phi_big @ x + Gam_big
    assert abs(ss.C @ x / ss.static_gain - 1) <= 1e-12, ss.C @ x  # measured 0
    # step compliance: first-step displacement per newton, from the modal solution
    ref = ss.C @ np.linalg.solve(ss.A, (Phi - np.eye(ss.order)) @ ss.B)
    assert abs(ss.C @ Gam / ref - 1) <= 1.2e-13, (ss.C @ Gam, ref)  # measured 2.4e-14


def test_million_step_coupled_run_stays_bounded(params, stored):
    """Explicit coupling (force held over the step) with a linear contact, h = 1e-5 s."""
    ss = model_of(stored["medium"])
    h, M = 1e-5, params.wheel_mass
    k_H = float(contact_stiffness(params.contact_constant, params.load))
    Phi, Gam = zoh(ss, h)
    n = ss.order
    L = np.zeros((n + 2, n + 2))  # state (x, u, u'), F = k_H (u - C x)
    L[:n, :n] = Phi - k_H * np.outer(Gam, ss.C)
    L[:n, n] = k_H * Gam
    L[n, :n] = h * h / (2 * M) * k_H * ss.C
    L[n, n] = 1 - h * h / (2 * M) * k_H
    L[n, n + 1] = h
    L[n + 1, :n] = h / M * k_H * ss.C
    L[n + 1, n] = -h / M * k_H
    L[n + 1, n + 1] = 1.0
    assert np.max(np.abs(np.linalg.eigvals(L))) < 1
    y = np.zeros(n + 2)
    y[n] = 1e-6  # 1 µm initial wheel offset
    peak = 0.0
    L2 = np.linalg.matrix_power(L, 10)
    for _ in range(100_000):  # 10⁶ steps, ten at a time
        y = L2 @ y
        peak = max(peak, abs(y[n]))
    assert np.all(np.isfinite(y)) and peak < 1e-5 and abs(y[n]) < 1e-9


def test_stale_fit_is_an_error(changed_params):
    _, changed = changed_params
    with pytest.raises(StaleFitError, match="fit --all --write"):
        load_fit(changed, "medium")


def test_fit_cli(capsys, params):
    """A fresh fit through the CLI: its reported errors are what the test measures on the
    same evaluation grid (1001 log-spaced frequencies of the band)."""
    assert main(["fit", "--pad", "stiff", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    f = np.geomspace(*doc["band"], 1001)
    rel = np.abs(model_of(doc).freqresp(f) / rail_receptance(params, "stiff", f, "causal").alpha
                 - 1)
    core = (f >= 6) & (f <= 700)
    for got, want in ((rel[core].max(), doc["max_rel_error_6_700"]),
                      (rel.max(), doc["max_rel_error_band"])):
        # measured ≤ 2.2e-7: |fit/α − 1| ≈ 6e-4 evaluated twice, 1e-10 apart
        assert abs(got / want - 1) <= 1.1e-6, (got, want)
    assert set(doc) >= {"A", "B", "C", "D", "order", "band", "max_rel_error_6_700",
                        "max_rel_error_band", "passive", "poles"}
    assert np.array(doc["A"]).shape == (doc["order"], doc["order"])
    assert np.array(doc["B"]).shape == (doc["order"], 1)
    assert np.array(doc["C"]).shape == (1, doc["order"])
