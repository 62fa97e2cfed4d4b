"""Mutation check of the test suite: break the code on purpose, one change at a time, and
see which tests fail (tests/README.md, "Mutations tried").

Each mutation is applied to a scratch copy of the tree (never to the working tree); the
copy is imported first through PYTHONPATH. Usage (from the repository root):

    .venv/bin/python tests/mutations.py                 # all
    .venv/bin/python tests/mutations.py kH-3.5%-low     # some, by id

A mutation whose text is no longer in the code is reported as "PATTERN NOT FOUND".
Not collected by pytest (the file name does not start with test_).
"""
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1]

# (id, module in railtrack/, text, replacement, pytest arguments)
MUTATIONS = [
 ("pad-delta+1%", "track/characteristics.py", "return Q / self.K_r + self.delta * np.tanh(Q / self.Q_c)", "return Q / self.K_r + 1.01 * self.delta * np.tanh(Q / self.Q_c)", "tests/test_characteristics.py"),
 ("fit-last-sample-dropped", "track/characteristics.py", "    Q[-1] = q_max\n", "    Q[-1] = q_max\n    u, Q = u[:-1], Q[:-1]\n", "tests/test_characteristics.py"),
 ("series-stiffness+1%", "track/equivalent.py", "return a * b / (a + b)", "return 1.01 * a * b / (a + b)", "tests/test_characteristics.py"),
 ("middle-zone-swapped", "track/equivalent.py", "middle = (self.k1r, self.k2e) if self.pad_first else (self.k1e, self.k2r)", "middle = (self.k1e, self.k2r) if self.pad_first else (self.k1r, self.k2e)", "tests/test_characteristics.py"),
 ("beam-shear-bc-x1.01", "track/beam.py", "rhs[..., 1] = np.asarray(force) / (2 * EI * kappa ** 3)", "rhs[..., 1] = 1.01 * np.asarray(force) / (2 * EI * kappa ** 3)", "tests/test_equilibrium.py"),
 ("newton-tol-1e-4", "track/equilibrium.py", "def solve_equilibrium(law, EI, Q, w_limit=np.inf, tol=1e-10, max_iter=60):", "def solve_equilibrium(law, EI, Q, w_limit=np.inf, tol=1e-4, max_iter=60):", "tests/test_equilibrium.py"),
 ("foundation-inertia-dropped-numerator", "frequency/receptance.py", "return kI * (kII - inertia) / (kI + kII - inertia)", "return kI * kII / (kI + kII - inertia)", "tests/test_receptance.py"),
 ("receptance-x1.5-above-500Hz", "frequency/receptance.py", "    return Receptance(f, alpha, pf, bf, damping)", "    alpha = np.where(f > 500, 1.5 * alpha, alpha)\n    return Receptance(f, alpha, pf, bf, damping)", "tests/test_receptance.py"),
 ("sleeper-whole-mass", "track/parameters.py", "return self.sleeper_mass / 2 / self.d", "return self.sleeper_mass / self.d", "tests/test_receptance.py"),
 ("hysteretic-sign", "track/damping.py", "return np.full(omega.shape, 1 + 1j * self.eta)", "return np.full(omega.shape, 1 - 1j * self.eta)", "tests/test_damping.py tests/test_receptance.py"),
 ("viscous-eta-x1.1", "track/damping.py", "return 1 + 1j * self.eta * omega / (2 * np.pi * self.f_viscous)", "return 1 + 1.1j * self.eta * omega / (2 * np.pi * self.f_viscous)", "tests/test_damping.py"),
 ("maxwell-conj", "track/damping.py", "return self.g0 + (np.asarray(self.g) * jwt / (1 + jwt)).sum(-1)", "return np.conj(self.g0 + (np.asarray(self.g) * jwt / (1 + jwt)).sum(-1))", "tests/test_damping.py"),
 ("maxwell-branch-x1.01", "track/damping.py", "return self.g0 + (np.asarray(self.g) * jwt / (1 + jwt)).sum(-1)", "return self.g0 + 1.01 * (np.asarray(self.g) * jwt / (1 + jwt)).sum(-1)", "tests/test_damping.py"),
 ("hertz-Estar-(1-nu)", "track/hertz.py", "E_star = E / (2 * (1 - nu ** 2))", "E_star = E / (2 * (1 - nu))", "tests/test_interaction.py"),
 ("kH-3.5%-low", "track/hertz.py", "return 1.5 * C_c ** (2 / 3)", "return 1.5 * 0.965 * C_c ** (2 / 3)", "tests/test_interaction.py"),
 ("contact-eta-sign", "frequency/interaction.py", "alpha_h = 1.0 / (k_H * (1 + 1j * eta_H))", "alpha_h = 1.0 / (k_H * (1 - 1j * eta_H))", "tests/test_interaction.py"),
 ("wheel-disp-sign", "frequency/interaction.py", "return FRFs(f, h_q, -alpha_w * h_q, alpha_r * h_q, wheel_mass, k_H, eta_H)", "return FRFs(f, h_q, alpha_w * h_q, alpha_r * h_q, wheel_mass, k_H, eta_H)", "tests/test_interaction.py"),
 ("rational-Or-not-squared", "frequency/roughness.py", "((O2 + self.Omega_r ** 2) * (O2 + self.Omega_c ** 2))", "((O2 + self.Omega_r) * (O2 + self.Omega_c ** 2))", "tests/test_interaction.py"),
 ("tabulated-width", "frequency/roughness.py", "10 ** (np.asarray(level_db, dtype=float) / 10) / (hi - lo)", "10 ** (np.asarray(level_db, dtype=float) / 10) / (1.02 * (hi - lo))", "tests/test_interaction.py"),
 ("temporal-psd-no-1/V", "frequency/roughness.py", "return psd(np.asarray(omega, dtype=float) / speed) / speed", "return psd(np.asarray(omega, dtype=float) / speed) / speed ** 1.01", "tests/test_interaction.py"),
 ("band-2pi-dropped", "frequency/spectra.py", "return np.sqrt((psd_at_nodes * w).sum(-1) * 2 * np.pi)", "return np.sqrt((psd_at_nodes * w).sum(-1) * 6.2)", "tests/test_interaction.py"),
 ("gauss-nodes-48-to-3", "frequency/spectra.py", "def band_rms(psd_of_omega, lower, upper, n=48):", "def band_rms(psd_of_omega, lower, upper, n=3):", "tests/test_interaction.py"),
 ("zoh-gamma-x1.001", "statespace/siso.py", "M[:n, n] = ss.B * h", "M[:n, n] = 1.001 * ss.B * h", "tests/test_statespace.py"),
 ("ss-eval-conj", "statespace/siso.py", "return (cb / (s[..., None] - lam)).sum(-1) + self.D", "return np.conj((cb / (s[..., None] - lam)).sum(-1) + self.D)",
  "tests/test_statespace.py -k 'vector_fit or matches_the_cli or narrow'"),  # a full run climbs to order 80
 ("vf-no-pole-relocation", "statespace/siso.py", "    for _ in range(n_iter):\n        real, cplx = _split(poles)", "    for _ in range(0):\n        real, cplx = _split(poles)", "tests/test_statespace.py"),
 ("percentile-10-90", "study.py", "np.percentile(v, [5, 50, 95], axis=0)", "np.percentile(v, [10, 50, 90], axis=0)", "tests/test_study.py"),
 ("spread-p95-p50", "study.py", "np.percentile(level, 95, axis=0) - np.percentile(level, 5, axis=0)", "np.percentile(level, 95, axis=0) - np.percentile(level, 50, axis=0)", "tests/test_study.py"),
 ("sens-per-10%-as-0.1", "study.py", "per_10 = np.log(1.1)", "per_10 = 0.1", "tests/test_study.py"),
 ("sens-columns-swapped", "study.py", "            out[f\"{q}_sens_elastic_db\"] = coef[1] * per_10\n            out[f\"{q}_sens_rigid_db\"] = coef[2] * per_10", "            out[f\"{q}_sens_elastic_db\"] = coef[2] * per_10\n            out[f\"{q}_sens_rigid_db\"] = coef[1] * per_10", "tests/test_study.py"),
 ("draw-same-U-both-ends", "study.py", "u = np.random.default_rng([settings.seed, i]).uniform(size=2)", "u = np.random.default_rng([settings.seed, i]).uniform(size=1).repeat(2)", "tests/test_study.py"),
 ("wheel-first-order", "timedomain/schemes.py", "return u + h * v + 0.5 * h * h * acc, v + h * acc", "return u + h * v, v + h * acc", "tests/test_wheel.py"),
 ("wheel-force-sign", "timedomain/schemes.py", "acc = (load - force) / mass", "acc = (load + force) / mass", "tests/test_wheel.py"),
 ("band-ratio-inverted", "frequency/spectra.py", "return 20 * np.log10(np.asarray(a) / np.asarray(b))", "return 20 * np.log10(np.asarray(b) / np.asarray(a))", "tests/test_calibration.py -k band_differences"),
 ("paper-w0-soft-1.466", "frequency/calibration.py", '"w0": {"soft": 1.465e-3,', '"w0": {"soft": 1.466e-3,', "tests/test_calibration.py -k verbatim"),
 ("EI-x1.01", "track/parameters.py", 'EI=val("rail", "E", "Pa") * val("rail", "I", "m^4"),', 'EI=1.01 * val("rail", "E", "Pa") * val("rail", "I", "m^4"),', "tests/test_receptance.py -k 'reference_inputs or homogeneous_damped'"),
 ("limit-error-relative-to-law", "track/equivalent.py", "return np.abs(law.load(w) * law.d - P) / P - tolerance", "return np.abs(law.load(w) * law.d - P) / (law.load(w) * law.d) - tolerance", "tests/test_characteristics.py -k applicability"),
 ("rail-mass-x1.01-in-receptance", "frequency/receptance.py", "return (m * omega[:, None] ** 2 - s) / EI", "return (1.01 * m * omega[:, None] ** 2 - s) / EI", "tests/test_receptance.py -k 'homogeneous_damped or one_layer'"),
 ("kH-exponent-0.34", "track/hertz.py", "np.asarray(load, dtype=float) ** (1 / 3)", "np.asarray(load, dtype=float) ** 0.334", "tests/test_interaction.py -k contact_of"),
 ("power-law-exponent-sign", "frequency/roughness.py", "** (-self.n)", "** (-self.n + 0.01)", "tests/test_interaction.py -k closed_form"),
 ("band-edges-1/5.9", "frequency/spectra.py", "return centre, centre * G ** (-1 / 6), centre * G ** (1 / 6)", "return centre, centre * G ** (-1 / 5.9), centre * G ** (1 / 5.9)", "tests/test_interaction.py"),
 ("causal-layers-swapped", "track/parameters.py", "pd = LayerDamping(pd.eta, pd.f_viscous, causal[0])", "pd = LayerDamping(pd.eta, pd.f_viscous, causal[1])", "tests/test_damping.py -k closed_forms"),
 ("study-row-ballast-fit", "study.py", "fit = variant.pad_fit.law", "fit = variant.ballast_fit.law", "tests/test_study.py -k drawn"),
 ("mixedpad-drift-term-dropped", "track/characteristics.py", "return cs + th * (ct - cs) + dth * (ut - us)", "return cs + th * (ct - cs)", "tests/test_characteristics.py -k mixed"),
 ("cli-json-conj", "cli/output.py", '"imag": z.imag.tolist()}', '"imag": (-z.imag).tolist()}', "tests/test_cli.py -k 'receptance or frf'"),
 ("closed-loop-sign", "statespace/siso.py", "A[n + 1, :n] = k_contact * ss.C / wheel_mass", "A[n + 1, :n] = -k_contact * ss.C / wheel_mass", "tests/test_statespace.py -k closed_loop"),
 ("re-mobility-sign", "statespace/siso.py", "return (-omega * ss(1j * omega).imag)", "return (omega * ss(1j * omega).imag)", "tests/test_statespace.py -k 'narrow or stable_passive'"),
 ("fit-core-weight-1", "statespace/siso.py", "w = 1 / np.abs(a_all) * np.where((f_all >= 6) & (f_all <= 700), core_weight, 1.0)", "w = 1 / np.abs(a_all) * np.where((f_all >= 6) & (f_all <= 700), 1.0, 1.0)", "tests/test_statespace.py -k committed"),
 # the native FMUs' C model (fmu_src/, relative to railtrack/): any load, load-scheduled
 ("native-blend-weights-swapped", "../fmu_src/railtrack_model.c", "    weight[0] = 1.0 - lam;\n    weight[1] = lam;", "    weight[0] = lam;\n    weight[1] = 1.0 - lam;", "tests/test_native_load.py -k probe"),
 ("native-blend-linear-in-F", "../fmu_src/railtrack_model.c", "        *lam = l < 0.0 ? 0.0 : (l > 1.0 ? 1.0 : l);", "        *lam = (F - g[j].static_load) / (g[j + 1].static_load - g[j].static_load) + 0.0 * l;", "tests/test_native_load.py -k probe"),
 ("native-hermite-slope-dropped", "../fmu_src/railtrack_model.c", "+ (t3 - 2.0 * t2 + t) * h * g[j].static_compliance", "+ 0.0 * h * g[j].static_compliance", "tests/test_native_load.py -k 'probe or static_deflection_is'"),
 ("native-filter-q-no-wc", "../fmu_src/railtrack_step.c", "const double q = v0 - u1 + p1 + wc * d0;", "const double q = v0 - u1 + p1;", "tests/test_native_load.py -k 'python_reference or clamps'"),
 ("native-filter-decay-dropped", "../fmu_src/railtrack_step.c", "double hk = m->scheduled ? h * c->ef : h;", "double hk = h;", "tests/test_native_load.py -k 'python_reference or fast'"),
 ("native-range-check-loose", "../fmu_src/railtrack_model.c", "} else if (!(F >= pad->load_min && F <= pad->load_max)) {", "} else if (!(F >= pad->load_min && F <= pad->load_max + 1000.0)) {", "tests/test_native_load.py -k out_of_range"),
 ("native-force-start-nominal", "../fmu_src/railtrack_model.c", "m->d.u[0][p] = L[p];   /* never set", "m->d.u[0][p] = pad->nominal;   /* never set", "tests/test_native_load.py -k static_deflection_is"),
 ("bay-weight+1%", "statespace/bayfits.py", "        return j, min(max(lam, 0.0), 1.0)", "        return j, min(max(1.01 * lam, 0.0), 1.0)", "tests/test_bayfits.py -k 'numpy or closed or switch'"),
 ("bay-blend-in-xi", "statespace/bayfits.py", "        s = math.sin(math.pi * float(xi))\n        u = s * s", "        s = float(xi) % 1.0\n        u = 2 * min(s, 1 - s)", "tests/test_bayfits.py -k 'closed or pinned or numpy'"),
 ("bay-switch-knots-dropped", "statespace/bayfits.py", "    u = sorted(set(np.linspace(0, 1, start).tolist()) | {x for p in u_sw for x in p})", "    u = sorted(set(np.linspace(0, 1, start).tolist()))", "tests/test_bayfits.py -k switch"),
 ("bay-digest-without-eta", "statespace/bayfiles.py", "params.kappa, params.eta_rail]", "params.kappa]", "tests/test_bayfits.py -k stale"),
 ("bayscheduled-convection-dropped", "statespace/bayscheduled.py", "* speed / f.bay", "* 0.0 / f.bay", "tests/test_bayscheduled.py -k velocity"),
 ("bayscheduled-hermite-a3-sign", "statespace/bayscheduled.py", "-12 * d / h ** 3 + 6 * (rate + rate_end) / h ** 2]", "12 * d / h ** 3 + 6 * (rate + rate_end) / h ** 2]", "tests/test_bayscheduled.py -k held"),
 ("floquet-substep-at-start", "statespace/bayscheduled.py", "fits.model((k + 0.5) / substeps)", "fits.model(k / substeps)", "tests/test_bayscheduled.py -k monodromy"),
]


def main(selected):
    scratch = Path(tempfile.mkdtemp(prefix="railtrack-mutation-"))
    dst = scratch / "tree"
    try:
        for mid, module, old, new, tests in MUTATIONS:
            if selected and mid not in selected:
                continue
            if dst.exists():
                shutil.rmtree(dst)
            shutil.copytree(SRC, dst, ignore=shutil.ignore_patterns(
                ".venv", ".git", "__pycache__", "fmu_build", "*.egg-info", "results"))
            path = dst / "railtrack" / module
            text = path.read_text()
            if text.count(old) != 1:
                print(f"{mid} | PATTERN NOT FOUND", flush=True)
                continue
            path.write_text(text.replace(old, new))
            t0 = time.time()
            try:
                r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                                    *shlex.split(tests)], cwd=dst, capture_output=True, text=True,
                                   timeout=400, env={"PYTHONPATH": str(dst), "PATH": "/usr/bin:/bin",
                                                     "MPLBACKEND": "Agg", "HOME": str(scratch),
                                                     "OMP_NUM_THREADS": "1"})
                out = r.stdout
            except subprocess.TimeoutExpired as exc:
                out = (exc.stdout or b"").decode() + "\n(timeout)"
            failed = sorted({ln.split(" ")[1].split("[")[0].split("::")[-1]
                             for ln in out.splitlines() if ln.startswith("FAILED")})
            last = out.strip().splitlines()[-1] if out.strip() else "(no output)"
            caught = "CAUGHT" if failed or "failed" in last or "F" in last.split(" ")[0] else "MISSED"
            print(f"{mid} | {caught} | {last} | {' '.join(failed)} ({time.time() - t0:.0f} s)",
                  flush=True)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main(set(sys.argv[1:]))
