/* The harness's per-step arithmetic in C: the regular step of the implicit cubic Hermite
 * coupling (railtrack/timedomain/schemes.py, _hermite) for one wheel on a native track FMU,
 * and the CSV formatter of the simulate table.
 *
 * Not part of any FMU: railtrack compiles it into a small library (railtrack/timedomain/
 * compiled.py) and calls it through ctypes. The stepping loop calls the FMU's own FMI 2.0
 * functions (fmi2SetReal, fmi2DoStep, fmi2GetReal, fmi2GetFMUstate, fmi2SetFMUstate), whose
 * addresses the caller takes from the library fmpy loaded, on the instance fmpy created.
 *
 * rt_hermite_run does exactly what the Python loop does for a regular step (in contact at
 * both ends, the cubic force non-negative), in the same order of operations (built with
 * -ffp-contract=off, so that no multiply-add is fused), and returns at the first step that
 * is not regular: the Python loop takes that one (halving, contact loss, impact) and calls
 * again. No allocation and no stdio in the stepping path.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "railtrack_master.h"

/* The loop's state, in and out: F, G, du, dv, dw, dwv, s_prev, fmax, fmin, lost_since. */
enum { S_F, S_G, S_DU, S_DV, S_DW, S_DWV, S_SPREV, S_FMAX, S_FMIN, S_LOST, S_N };

static int fmu_step(const rt_fmu *f, double t, double h, const double *u, double *out)
{
    int s = f->set_real(f->component, f->vr_in, f->n_in, u);
    if (s > 1)
        return s;
    s = f->do_step(f->component, t, h, 1);
    if (s > 1)
        return s;
    s = f->get_real(f->component, f->vr_out, f->n_out, out);
    return s > 1 ? s : 0;
}

/* Regular steps k0 <= k < k1; returns the first k not taken (k1 when all were taken, -1
 * after an FMI failure, described in *err). Rows every `every` steps into cols[0..6]
 * (t, F, wheel, rail, wheel velocity, rail velocity, roughness) and lost[]. */
RT_EXPORT long rt_hermite_run(const rt_fmu *f, const rt_hermite *k, long k0, long k1,
                    const double *r_nodes, const double *dr_nodes, long every,
                    double *const *cols, int8_t *lost, double *st, rt_error *err)
{
    const double h = k->h, Q = k->Q, C_c = k->C_c, delta0 = k->delta0, w0 = k->w0;
    const double a = k->a, c = k->c, E = k->E, Bc = k->Bc, c4 = k->c4, c3 = k->c3;
    double F = st[S_F], G = st[S_G], du = st[S_DU], dv = st[S_DV], dw = st[S_DW];
    double dwv = st[S_DWV], s_prev = st[S_SPREV], fmax = st[S_FMAX], fmin = st[S_FMIN];
    int lost_since = st[S_LOST] != 0.0;
    double u[4], out[2];
    long kk;
    for (kk = k0; kk < k1; kk++) {
        const double t = (double)kk * h;
        double r1, dr1, wf, wvf, f00, P, qq, c1, c0, x, beta2, beta1, y;
        double F1, G1, dF1, a2, a3, qa, qb, disc;
        int i, s, positive_, zero_der;
        if (!(F > 0.0))
            break;
        r1 = r_nodes[kk + 1];
        dr1 = dr_nodes[kk + 1];
        /* free response: the start force held over the step, rolled back (kd00, kv00
         * leave out the track's part of a constant F - Q: railtrack.timedomain.schemes) */
        s = f->get_state(f->component, f->state);
        if (s > 1) {
            err->call = 2, err->status = s, err->t = t, err->force = Q;
            kk = -1;
            break;
        }
        u[0] = F, u[1] = 0.0, u[2] = 0.0, u[3] = 0.0;
        s = fmu_step(f, t, h, u, out);
        if (s) {
            err->call = 1, err->status = s, err->t = t, err->force = F;
            kk = -1;
            break;
        }
        wf = out[0], wvf = out[1];
        s = f->set_state(f->component, *f->state);
        if (s > 1) {
            err->call = 3, err->status = s, err->t = t, err->force = Q;
            kk = -1;
            break;
        }
        f00 = F - Q;
        P = (delta0 + du + dv * h - (wf - w0) + r1 + k->kd00 * f00 + k->kd01 * G) - a * Q;
        if (!(P > 0.0))
            break;
        qq = dv - wvf + dr1 + k->kv00 * f00 + k->kv01 * G - c * Q;
        c1 = E * P - Bc * qq, c0 = -P;
        x = s_prev;
        zero_der = 0;
        for (i = 0; i < 30; i++) {
            const double val = (((c4 * x + c3) * x + 1.0) * x + c1) * x + c0;
            const double der = ((4 * c4 * x + 3 * c3) * x + 2.0) * x + c1;
            double stp;
            if (der == 0.0) { /* Python divides by zero here; the general step decides */
                zero_der = 1;
                break;
            }
            stp = val / der;
            x -= stp;
            if (fabs(stp) <= 4e-16 * x)
                break;
        }
        if (zero_der)
            break;
        if (!(x > 0.0 && fabs((((c4 * x + c3) * x + 1.0) * x + c1) * x + c0) <= 1e-12 * P))
            break;
        beta2 = 1.0 - E * x, beta1 = -Bc * x;
        y = (fabs(beta2) >= fabs(beta1) ? (qq + c * C_c * pow(x, 3)) / beta2
             : -(x * x - P - a * C_c * pow(x, 3)) / beta1);
        F1 = C_c * pow(x, 3);
        G1 = 1.5 * C_c * x * y;
        dF1 = F1 - Q;
        a2 = k->t20 * f00 + k->t21 * G + k->u20 * dF1 + k->u21 * G1;
        a3 = k->t30 * f00 + k->t31 * G + k->u30 * dF1 + k->u31 * G1;
        /* the cubic stays >= 0: F > 0 and F1 > 0, check its interior minimum */
        positive_ = 1;
        qa = a3 / 2, qb = a2;
        disc = qb * qb - 4 * qa * G;
        if (qa != 0.0 && disc >= 0.0) {
            const double sq = sqrt(disc);
            const double taus[2] = {(-qb - sq) / (2 * qa), (-qb + sq) / (2 * qa)};
            for (i = 0; i < 2; i++) {
                const double tau = taus[i];
                if (0.0 < tau && tau < h
                    && F + tau * (G + tau * (a2 / 2 + tau * a3 / 6)) < -1e-12 * Q)
                    positive_ = 0;
            }
        }
        if (!positive_)
            break;
        /* a regular step: its row (the state at its start), then the step */
        if (kk % every == 0) {
            long j = kk / every;
            cols[0][j] = t;
            cols[1][j] = F;
            cols[2][j] = w0 + delta0 + du;
            cols[3][j] = w0 + dw;
            cols[4][j] = dv;
            cols[5][j] = dwv;
            cols[6][j] = r_nodes[kk];
            lost[j] = (int8_t)lost_since;
            lost_since = 0;
        }
        u[0] = F, u[1] = G, u[2] = a2, u[3] = a3;
        s = fmu_step(f, t, h, u, out);
        if (s) {
            err->call = 1, err->status = s, err->t = t, err->force = F;
            kk = -1;
            break;
        }
        {
            const double du1 = du + dv * h + k->Wu[0] * f00 + k->Wu[1] * G + k->Wu[2] * a2
                               + k->Wu[3] * a3;
            dv = dv + k->Wv[0] * f00 + k->Wv[1] * G + k->Wv[2] * a2 + k->Wv[3] * a3;
            du = du1;
        }
        dw = out[0] - w0, dwv = out[1], F = F1, G = G1, s_prev = x;
        if (F > fmax)
            fmax = F;
        if (F < fmin)
            fmin = F;
    }
    st[S_F] = F, st[S_G] = G, st[S_DU] = du, st[S_DV] = dv, st[S_DW] = dw, st[S_DWV] = dwv;
    st[S_SPREV] = s_prev, st[S_FMAX] = fmax, st[S_FMIN] = fmin;
    st[S_LOST] = lost_since ? 1.0 : 0.0;
    return kk;
}

/* ---- several wheels (railtrack/timedomain/cosim_wheels.py, simulate_wheels) ------------ */


/* x = A^-1 b for the n x n matrix A (row-major, overwritten), Gaussian elimination with
 * partial pivoting; 0 when A is singular. Each pivot's reciprocal is taken once and
 * multiplied (the Newton steps it solves for agree with numpy.linalg.solve's to rounding:
 * the Newton iteration converges to the same root). */
static int solve_dense(double *A, double *b, long n)
{
    double inv[2 * RT_MAX_WHEELS];
    long i, j, c;
    for (c = 0; c < n; c++) {
        double *const Ac = A + c * n;
        long piv = c;
        for (i = c + 1; i < n; i++)
            if (fabs(A[i * n + c]) > fabs(A[piv * n + c]))
                piv = i;
        if (A[piv * n + c] == 0.0)
            return 0;
        if (piv != c) {
            double tmp;
            for (j = c; j < n; j++) { /* the columns left of c are not read again */
                tmp = Ac[j], Ac[j] = A[piv * n + j], A[piv * n + j] = tmp;
            }
            tmp = b[c], b[c] = b[piv], b[piv] = tmp;
        }
        inv[c] = 1.0 / Ac[c];
        for (i = c + 1; i < n; i++) {
            double *const Ai = A + i * n;
            const double m = Ai[c] * inv[c];
            for (j = c + 1; j < n; j++)
                Ai[j] -= m * Ac[j];
            b[i] -= m * b[c];
        }
    }
    for (i = n - 1; i >= 0; i--) {
        double acc = b[i];
        for (j = i + 1; j < n; j++)
            acc -= A[i * n + j] * b[j];
        b[i] = acc * inv[i];
    }
    return 1;
}

/* z = pq + L f (2N) */
static void affine(const double *L, const double *pq, const double *f, double *z, long n2)
{
    long i, j;
    for (i = 0; i < n2; i++) {
        double acc = 0.0;
        for (j = 0; j < n2; j++)
            acc += L[i * n2 + j] * f[j];
        z[i] = pq[i] + acc;
    }
}

/* Regular steps k0 <= k < k1 of N wheels: every wheel in contact at the start and at the
 * end (Newton from the previous forces converged, every end compression > 0); returns the
 * first k not taken (-1 after an FMI failure). st: F, G, du, dv, dw, dwv (N each), fmax,
 * fmin; lost_since (N). Rows every `every` steps into cols[0..5] (F, u, w, v, wv, r;
 * (rows, N) each) and lost (rows, N); r_nodes, dr_nodes (n + 1, N). */
RT_EXPORT long rt_wheels_run(const rt_fmu *f, const rt_wheels *k, long k0, long k1,
                             const double *r_nodes, const double *dr_nodes, long every,
                             double *const *cols, int8_t *lost, double *st,
                             int8_t *lost_since, rt_error *err)
{
    const long N = k->N, n2 = 2 * N;
    const double h = k->h, Q = k->Q, C_c = k->C_c, delta0 = k->delta0;
    double *F = st, *G = st + N, *du = st + 2 * N, *dv = st + 3 * N, *dw = st + 4 * N;
    double *dwv = st + 5 * N, *fmax = st + 6 * N, *fmin = st + 6 * N + 1;
    double u[4 * RT_MAX_WHEELS], out[2 * RT_MAX_WHEELS], f0[2 * RT_MAX_WHEELS];
    double pq[2 * RT_MAX_WHEELS], y[2 * RT_MAX_WHEELS], f1[2 * RT_MAX_WHEELS];
    double z[2 * RT_MAX_WHEELS], R[2 * RT_MAX_WHEELS], ds[RT_MAX_WHEELS];
    double J[4 * RT_MAX_WHEELS * RT_MAX_WHEELS], a[4 * RT_MAX_WHEELS];
    double d2[RT_MAX_WHEELS], d3[RT_MAX_WHEELS]; /* 2nd, 3rd force derivatives at the start */
    long kk, i, j, c, it;
    int extrapolate = 0; /* d2, d3 from the previous step (not at a call's first step) */
    if (N < 1 || N > RT_MAX_WHEELS)
        return k0;
    for (kk = k0; kk < k1; kk++) {
        const double t = (double)kk * h;
        int s, converged = 0, regular = 1;
        for (j = 0; j < N; j++)
            if (!(F[j] > 0.0))
                regular = 0;
        if (!regular)
            break;
        s = f->get_state(f->component, f->state);
        if (s > 1) {
            err->call = 2, err->status = s, err->t = t, err->force = Q;
            return -1;
        }
        for (j = 0; j < N; j++)
            u[j] = F[j], u[N + j] = 0.0, u[2 * N + j] = 0.0, u[3 * N + j] = 0.0;
        s = fmu_step(f, t, h, u, out);
        if (s) {
            err->call = 1, err->status = s, err->t = t, err->force = F[0];
            return -1;
        }
        s = f->set_state(f->component, *f->state);
        if (s > 1) {
            err->call = 3, err->status = s, err->t = t, err->force = Q;
            return -1;
        }
        for (j = 0; j < N; j++) {
            f0[j] = F[j] - Q, f0[N + j] = G[j];
            z[j] = delta0 + du[j] + dv[j] * h - (out[j] - k->w0[j]) + r_nodes[(kk + 1) * N + j];
            z[N + j] = dv[j] - out[N + j] + dr_nodes[(kk + 1) * N + j];
        }
        affine(k->L0, z, f0, pq, n2);
        /* Newton from the previous step's cubic continued over this one (the Python loop
         * starts from the previous forces: the same root, to rounding, in fewer steps) */
        for (j = 0; j < N; j++) {
            if (extrapolate) {
                y[j] = F[j] + h * (G[j] + h * (0.5 * d2[j] + h * d3[j] / 6.0));
                y[N + j] = G[j] + h * (d2[j] + 0.5 * h * d3[j]);
            } else {
                y[j] = F[j], y[N + j] = G[j];
            }
        }
        for (it = 0; it < 60 && !converged; it++) {
            for (j = 0; j < N; j++)
                f1[j] = y[j] - Q, f1[N + j] = y[N + j];
            affine(k->L1, pq, f1, z, n2);
            for (j = 0; j < N; j++) {
                const double dd = z[N + j];
                ds[j] = sqrt(z[j] > 0.0 ? z[j] : 0.0);
                R[j] = y[j] - C_c * (ds[j] * ds[j] * ds[j]);
                R[N + j] = y[N + j] - 1.5 * C_c * ds[j] * dd;
            }
            for (i = 0; i < n2; i++)
                for (c = 0; c < n2; c++)
                    J[i * n2 + c] = (i == c ? 1.0 : 0.0);
            for (j = 0; j < N; j++) {
                const double gd = 1.5 * C_c * ds[j];
                const double gr = 0.75 * C_c * z[N + j] / (ds[j] > 1e-300 ? ds[j] : 1e-300);
                for (c = 0; c < n2; c++) {
                    J[j * n2 + c] -= gd * k->L1[j * n2 + c];
                    J[(N + j) * n2 + c] -= gr * k->L1[j * n2 + c] + gd * k->L1[(N + j) * n2 + c];
                }
            }
            if (!solve_dense(J, R, n2))
                break;
            converged = 1;
            for (i = 0; i < n2; i++) {
                y[i] -= R[i];
            }
            for (i = 0; i < n2; i++)
                if (!(fabs(R[i]) <= 1e-11 * (Q + fabs(y[i]))))
                    converged = 0;
        }
        if (!converged)
            break; /* the general step decides (and reports) */
        for (j = 0; j < N; j++)
            f1[j] = y[j] - Q, f1[N + j] = y[N + j];
        affine(k->L1, pq, f1, z, n2);
        for (j = 0; j < N; j++)
            if (!(z[j] > 0.0))
                regular = 0;
        if (!regular)
            break; /* a wheel leaves the rail: the active set, in Python */
        /* a regular step: its row (the state at its start), then the step */
        if (kk % every == 0) {
            const long row = (kk / every) * N;
            for (j = 0; j < N; j++) {
                cols[0][row + j] = F[j];
                cols[1][row + j] = k->w0[j] + delta0 + du[j];
                cols[2][row + j] = k->w0[j] + dw[j];
                cols[3][row + j] = dv[j];
                cols[4][row + j] = dwv[j];
                cols[5][row + j] = r_nodes[kk * N + j];
                lost[row + j] = lost_since[j];
                lost_since[j] = 0;
            }
        }
        for (i = 0; i < 4; i++)
            for (j = 0; j < N; j++)
                a[i * N + j] = (k->T0[2 * i] * f0[j] + k->T0[2 * i + 1] * f0[N + j])
                               + (k->T1[2 * i] * f1[j] + k->T1[2 * i + 1] * f1[N + j]);
        for (i = 0; i < 4 * N; i++)
            u[i] = a[i] + (i < N ? Q : 0.0);
        s = fmu_step(f, t, h, u, out);
        if (s) {
            err->call = 1, err->status = s, err->t = t, err->force = y[0];
            return -1;
        }
        for (j = 0; j < N; j++) {
            double wu = 0.0, wv = 0.0;
            for (i = 0; i < 4; i++)
                wu += k->Wu[i] * a[i * N + j], wv += k->Wv[i] * a[i * N + j];
            du[j] = du[j] + dv[j] * h + wu;
            dv[j] = dv[j] + wv;
            dw[j] = out[j] - k->w0[j];
            dwv[j] = out[N + j];
            F[j] = y[j] > 0.0 ? y[j] : 0.0;
            G[j] = y[N + j];
            d2[j] = a[2 * N + j] + h * a[3 * N + j];
            d3[j] = a[3 * N + j];
            if (F[j] > *fmax)
                *fmax = F[j];
            if (F[j] < *fmin)
                *fmin = F[j];
        }
        extrapolate = 1;
    }
    return kk;
}

/* "%.12g" of v into out (at least 32 bytes), as Python formats it (nan without a sign);
 * returns the length. Twelve digits from one correctly rounded scaling by an exact power
 * of ten (rounding is monotonic, so only a scaled fraction of exactly one half is
 * ambiguous: it and those within two ulps of it go to snprintf, which rounds the exact
 * binary value half to even, as Python does), and so does anything beyond 1e+-22 (where
 * the power of ten is not exact). */
static int format_g12(double v, char *out)
{
    static const double p10[23] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10,
                                   1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19,
                                   1e20, 1e21, 1e22};
    char digits[12];
    double a, scaled, fl, n;
    int e, p, i, len = 0, last, tries;
    if (isnan(v)) {
        memcpy(out, "nan", 4);
        return 3;
    }
    if (v == 0.0) { /* the contact_lost columns: mostly zeros */
        if (signbit(v)) {
            memcpy(out, "-0", 3);
            return 2;
        }
        memcpy(out, "0", 2);
        return 1;
    }
    if (isinf(v))
        return snprintf(out, 32, "%.12g", v);
    a = fabs(v);
    {
        /* the binary exponent from the bits (frexp and floor are library calls: this runs
         * for every value of the table); a subnormal goes to snprintf below (p > 22) */
        uint64_t bits;
        memcpy(&bits, &a, sizeof bits);
        e = (int)(bits >> 52) - 1023; /* a in [2^e, 2^(e+1)) */
        if (e < -1022)
            return snprintf(out, 32, "%.12g", v);
        /* floor(e log10 2) within one for |e| <= 1100 (78913 / 2^18 = log10 2 to 2e-7), the
         * decimal exponent then corrected below */
        e = e >= 0 ? (e * 78913) >> 18 : -((-e * 78913 + 262143) >> 18);
    }
    for (tries = 0; tries < 3; tries++) {
        p = 11 - e;
        if (p > 22 || p < -22)
            return snprintf(out, 32, "%.12g", v);
        scaled = p >= 0 ? a * p10[p] : a / p10[-p];
        if (scaled >= 1e12) { /* log10 rounded: one decade off */
            e += 1;
            continue;
        }
        if (scaled < 1e11) {
            e -= 1;
            continue;
        }
        fl = (double)(long long)scaled; /* floor: 1e11 <= scaled < 1e12 */
        if (fabs(scaled - fl - 0.5) <= 0x1p-12) /* two ulps of any scaled < 2^40 */
            return snprintf(out, 32, "%.12g", v);
        n = scaled - fl > 0.5 ? fl + 1.0 : fl;
        if (n >= 1e12) { /* rounded up to the next decade: 1.00000000000e(e+1) */
            n = 1e11;
            e += 1;
        }
        break;
    }
    if (tries == 3)
        return snprintf(out, 32, "%.12g", v);
    {
        /* two digits at a time; the halves of n < 10^12 fit 32-bit arithmetic */
        static const char pairs[201] =
            "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
            "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
            "8081828384858687888990919293949596979899";
        const long long m = (long long)n;
        uint32_t hi = (uint32_t)(m / 1000000), lo = (uint32_t)(m % 1000000);
        for (i = 10; i >= 6; i -= 2) {
            memcpy(digits + i, pairs + 2 * (lo % 100), 2);
            lo /= 100;
        }
        for (i = 4; i >= 0; i -= 2) {
            memcpy(digits + i, pairs + 2 * (hi % 100), 2);
            hi /= 100;
        }
    }
    for (last = 11; last > 0 && digits[last] == '0'; last--)
        ;
    if (v < 0)
        out[len++] = '-';
    if (e < -4 || e >= 12) {
        out[len++] = digits[0];
        if (last > 0) {
            out[len++] = '.';
            for (i = 1; i <= last; i++)
                out[len++] = digits[i];
        }
        {
            const int x = e < 0 ? -e : e;
            out[len++] = 'e';
            out[len++] = e < 0 ? '-' : '+';
            if (x >= 100)
                out[len++] = (char)('0' + x / 100);
            out[len++] = (char)('0' + x / 10 % 10);
            out[len++] = (char)('0' + x % 10);
        }
        return len;
    }
    if (e < 0) {
        out[len++] = '0';
        out[len++] = '.';
        for (i = 0; i < -e - 1; i++)
            out[len++] = '0';
        for (i = 0; i <= last; i++)
            out[len++] = digits[i];
        return len;
    }
    for (i = 0; i <= e; i++)
        out[len++] = digits[i];
    if (last > e) {
        out[len++] = '.';
        for (i = e + 1; i <= last; i++)
            out[len++] = digits[i];
    }
    return len;
}

/* Rows [0, rows) of the row-major table `data` (rows x ncols) as CSV, each value as
 * Python's "%.12g" (format_g12), into buf; returns the bytes written, or -1 when buf
 * (size bytes) is too small. */
RT_EXPORT long rt_format_csv(const double *data, long rows, long ncols, char *buf, long size)
{
    long n = 0, i, j;
    for (i = 0; i < rows; i++) {
        for (j = 0; j < ncols; j++) {
            if (size - n < 34)
                return -1;
            n += format_g12(data[i * ncols + j], buf + n);
            buf[n++] = j + 1 < ncols ? ',' : '\n';
        }
    }
    return n;
}
