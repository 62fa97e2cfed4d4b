/* RailTrack native FMU: the exact step coefficients and co-simulation (see
 * railtrack_model.h). */
#include <math.h>
#include <string.h>

#include "railtrack_internal.h"
#include "railtrack_phi.h"

/* ---- exact step coefficients ---------------------------------------------------------- */

/* phi_1 .. phi_RT_SER of z into ph[0 .. RT_SER-1], from phi_1..phi_4 (phis): beyond, the
 * forward recurrence phi_{j+1} = (phi_j - 1/j!) / z where |z| >= j + 1 (stable there), else
 * the series sum_i z^i / (i + j + 1)! (its terms fall by |z| / (i + j + 2) < 1) */
static void phi_series(cplx z, const cplx phi[4], cplx ph[RT_SER])
{
    double r = hypot(z.re, z.im), inv_fact = 1.0 / 24.0;   /* 1/j! for j = 4 */
    for (int j = 0; j < 4 && j < RT_SER; j++)
        ph[j] = phi[j];
    for (int j = 4; j < RT_SER; j++) {   /* ph[j] = phi_{j+1}; inv_fact = 1/j! */
        if (r >= (double)(j + 1)) {
            cplx t = ph[j - 1];
            t.re -= inv_fact;
            ph[j] = cdiv(t, z);
        } else {
            cplx p = {0.0, 0.0}, term;
            double f = inv_fact / (double)(j + 1);   /* 1/(j+1)! */
            term.re = f;
            term.im = 0.0;
            for (int i = 0; i < 60; i++) {
                p.re += term.re;
                p.im += term.im;
                term = cmul(term, z);
                term.re /= (double)(i + j + 2);
                term.im /= (double)(i + j + 2);
            }
            ph[j] = p;
        }
        inv_fact /= (double)(j + 1);
    }
}

/* Re(mu h) below which e^{mu h} (< 1e-304) is 0 to double precision */
#define RT_DECAYED (-700.0)
#define RT_FILTER_GONE 600.0   /* Re(nu h) above which e^{-nu h} (< 1e-260) is dropped */

static const rt_coeffs *coeffs(rt_instance *m, double h)
{
    rt_coeffs *c;
    const double wc = m->wc;
    for (int i = 0; i < RT_CACHE; i++)
        if (m->cache[i].h == h)
            return &m->cache[i];
    c = &m->cache[m->cache_next];
    m->cache_next = (m->cache_next + 1) % RT_CACHE;
    c->ef = exp(-wc * h);
    for (int k = 0; k < m->n_blk; k++) {
        const rt_block *b = m->blk[k].b;
        cplx z = {b->a * h, -b->b * h};        /* mu = a - i b */
        cplx ez, phi[4];
        if (z.re < RT_DECAYED && (!m->scheduled || c->ef == 0.0)) {
            /* e^{mu h} below 1e-304: the step ends in the static state of the held force.
             * G_j = beta h^{j+1} phi_j by G_0 = -beta/mu, G_j = (G_{j-1} - beta h^j/j!)/mu,
             * without z (mu h overflows for h near the largest double); the rate terms
             * of a force that is not held may be infinite: rt_do_step refuses those */
            cplx mu = {b->a, -b->b}, one = {1.0, 0.0};
            c->E[k][0] = c->E[k][1] = 0.0;
            for (int p = 0; p < RT_NP; p++) {
                if (m->scheduled) {   /* the filter has settled too: F - Fm is 0 */
                    for (int j = 0; j < 4; j++)
                        c->G[k][p][j][0] = c->G[k][p][j][1] = 0.0;
                    for (int j = 0; j < RT_SER; j++)
                        c->S[k][j][0] = c->S[k][j][1] = 0.0;
                    continue;
                }
                cplx beta = {b->B1[p], b->two ? b->B2[p] : 0.0};
                cplx g = cdiv(one, mu), hj = {1.0, 0.0};
                g = cmul(beta, g);
                g.re = -g.re;
                g.im = -g.im;
                for (int j = 0; j < 4; j++) {
                    if (j > 0) {
                        hj.re *= h / j;
                        g.re -= beta.re * hj.re;
                        g.im -= beta.im * hj.re;
                        g = cdiv(g, mu);
                    }
                    c->G[k][p][j][0] = g.re;
                    c->G[k][p][j][1] = g.im;
                }
            }
            continue;
        }
        phis(z, &ez, phi);
        c->E[k][0] = ez.re;
        c->E[k][1] = ez.im;
        if (m->scheduled) {
            cplx zn = {(b->a + wc) * h, -b->b * h}, en;   /* nu = mu + wc */
            cplx ph[RT_SER];
            double hk = h;
            phi_series(z, phi, ph);
            for (int j = 0; j < RT_SER; j++) {   /* Taylor terms of F - Fm: phi of mu h */
                c->S[k][j][0] = ph[j].re * hk;
                c->S[k][j][1] = ph[j].im * hk;
                hk *= h;
            }
            if (zn.re > RT_FILTER_GONE) {
                /* e^{-wc h} phi_j(nu h) h^j overflows (and underflows) as a product: the
                 * deviation has died out within the step, and its response is that of the
                 * whole deviation decayed by e^{mu h}: G_j = beta e^{mu h} / nu^{j+1} (the
                 * dropped terms are e^{-nu h} (nu h)^j of these, below 1e-250) */
                cplx nu = {b->a + wc, -b->b}, one = {1.0, 0.0}, inv = cdiv(one, nu);
                for (int p = 0; p < RT_NP; p++) {
                    cplx bp = {b->B1[p], b->two ? b->B2[p] : 0.0};
                    cplx g = cmul(cmul(bp, ez), inv);
                    for (int j = 0; j < 4; j++) {
                        c->G[k][p][j][0] = g.re;
                        c->G[k][p][j][1] = g.im;
                        g = cmul(g, inv);
                    }
                }
                continue;
            }
            phis(zn, &en, phi);
        }
        for (int p = 0; p < RT_NP; p++) {
            cplx beta = {b->B1[p], b->two ? b->B2[p] : 0.0};
            double hk = m->scheduled ? h * c->ef : h;
            block_gains(beta, phi, hk, h, c->G[k][p]);
        }
    }
    c->h = h;
    return c;
}

/* ---- co-simulation -------------------------------------------------------------------- */

static int check_step(rt_instance *m, double t, double h)
{
    double tol;
    if (m->d.phase != RT_RUNNING || !m->pad) {
        rt_log(m, RT_DISCARD, "logStatusDiscard",
               "doStep refused: the FMU is not initialised (exitInitializationMode failed "
               "or was not called)");
        return RT_DISCARD;
    }
    if (!(h > 0.0) || !isfinite(h)) {
        rt_log(m, RT_DISCARD, "logStatusDiscard",
               "doStep refused: step size must be finite and > 0 s, got %g", h);
        return RT_DISCARD;
    }
    tol = 1e-9 * (fabs(m->d.time) > 1.0 ? fabs(m->d.time) : 1.0);
    if (!isfinite(t) || t < m->d.time - tol) {
        rt_log(m, RT_DISCARD, "logStatusDiscard",
               "doStep refused: step from t = %.17g s would go backwards (communication time "
               "is %.17g s)", t, m->d.time);
        return RT_DISCARD;
    }
    if (t > m->d.time + tol) {
        rt_log(m, RT_DISCARD, "logStatusDiscard",
               "doStep refused: step starts at t = %.17g s, but the previous one ended at "
               "%.17g s", t, m->d.time);
        return RT_DISCARD;
    }
    for (int k = 0; k < 4; k++)
        for (int p = 0; p < RT_NP; p++)
            if (!isfinite(m->d.u[k][p])) {
                const char *suffix = k == 0 ? "" : (k == 1 ? "_rate" : (k == 2 ? "_rate2"
                                                                              : "_rate3"));
                if (RT_NP == 1)
                    rt_log(m, RT_DISCARD, "logStatusDiscard",
                           "doStep refused: contact_force%s must be finite, got %g", suffix,
                           m->d.u[k][p]);
                else
                    rt_log(m, RT_DISCARD, "logStatusDiscard",
                           "doStep refused: contact_force%s[%d] must be finite, got %g",
                           suffix, p + 1, m->d.u[k][p]);
                return RT_DISCARD;
            }
    return RT_OK;
}

/* scheduled outputs at the filtered loads Fm_p: the blend's weights at their mean (one
 * port: Fm itself), w_p = w0_p + sum_i lam_i C_i[p] x_i and the velocity
 * dw0_p/dt + sum_i lam_i C_i[p] (A_i x_i + B_i (F - Fm)); w0_p: the static curve (several
 * ports: rt_wheel_deflections at the Fm_p, its rate by the static matrix at the mean) */
void rt_sched_outputs(rt_instance *m)
{
    const rt_pad *pad = m->pad;
    double lam, y[2][RT_NP], v[2][RT_NP], u[RT_NP], w0[RT_NP], dw0[RT_NP], Fm = 0.0;
    int j, k;
    for (int p = 0; p < RT_NP; p++) {
        Fm += m->d.xf[2 * p];
        u[p] = m->d.u[0][p] - m->d.xf[2 * p];
        y[0][p] = y[1][p] = v[0][p] = v[1][p] = 0.0;
    }
    Fm = RT_NP == 1 ? m->d.xf[0] : Fm / RT_NP;
    j = rt_blend(pad, Fm, &lam);
    for (k = 0; k < m->n_blk && m->blk[k].model < j; k++)
        ;
    for (; k < m->n_blk && m->blk[k].model <= j + 1; k++) {
        const rt_blk *e = &m->blk[k];
        const int s = e->model - j, i = e->i;
        for (int p = 0; p < RT_NP; p++) {
            y[s][p] += e->b->C1[p] * m->d.x[i];
            v[s][p] += e->CA[p][0] * m->d.x[i];
            if (e->b->two) {
                y[s][p] += e->b->C2[p] * m->d.x[i + 1];
                v[s][p] += e->CA[p][1] * m->d.x[i + 1];
            }
        }
    }
#if RT_NP > 1
    {
        double Fb[RT_NP], S[RT_NP][RT_NP];
        for (int p = 0; p < RT_NP; p++)
            Fb[p] = m->d.xf[2 * p];
        rt_wheel_deflections(pad, Fb, w0);
        rt_static_matrix(pad, Fm, S);
        for (int p = 0; p < RT_NP; p++) {
            dw0[p] = 0.0;
            for (int q = 0; q < RT_NP; q++)
                dw0[p] += S[p][q] * m->d.xf[2 * q + 1];
        }
    }
#else
    {
        double slope;
        w0[0] = rt_static_curve(pad, Fm, 0, &slope);
        dw0[0] = slope * m->d.xf[1];
    }
#endif
    for (int p = 0; p < RT_NP; p++) {
        double f0 = 0.0, f1 = 0.0;
        for (int q = 0; q < RT_NP; q++) {
            f0 += m->CB[j][p][q] * u[q];
            f1 += pad->count > 1 ? m->CB[j + 1][p][q] * u[q] : 0.0;
        }
        m->d.disp[p] = w0[p] + ((1.0 - lam) * y[0][p] + lam * y[1][p]);
        m->d.vel[p] = dw0[p] + (1.0 - lam) * (v[0][p] + f0)
            + lam * (pad->count > 1 ? v[1][p] + f1 : 0.0);
    }
}

static void sched_end(rt_instance *m, double h);

/* the scheduled step under force cubics by the Taylor series of e_p = F_p - Fm_p (wc h
 * small): z(h) = e^{mu h} z(0) + sum_p beta_p sum_m e_pm h^{m+1} phi_{m+1}(mu h) */
static int sched_series(rt_instance *m, const rt_coeffs *c, double h)
{
    const double wc = m->wc;
    double f[RT_NP][RT_SER + 1], e[RT_NP][RT_SER];
    for (int p = 0; p < RT_NP; p++) {
        double fm = 0.0, dfm = 0.0, hm = 1.0;
        f[p][0] = m->d.xf[2 * p];
        f[p][1] = m->d.xf[2 * p + 1];
        for (int j = 0; j + 2 <= RT_SER; j++)
            f[p][j + 2] = wc * wc * ((j < 4 ? m->d.u[j][p] : 0.0) - f[p][j])
                - 2.0 * wc * f[p][j + 1];
        for (int j = 0; j < RT_SER; j++)
            e[p][j] = (j < 4 ? m->d.u[j][p] : 0.0) - f[p][j];
        for (int j = 0; j < RT_SER; j++) {   /* Fm(h), Fm'(h) by their Taylor series */
            fm += f[p][j] * hm;
            dfm += f[p][j + 1] * hm;
            hm *= h / (double)(j + 1);
        }
        m->d.xf[2 * p] = fm;
        m->d.xf[2 * p + 1] = dfm;
    }
    for (int k = 0; k < m->n_blk; k++) {
        const rt_blk *b = &m->blk[k];
        const int i = b->i;
        double g1 = 0.0, g2 = 0.0;
        for (int p = 0; p < RT_NP; p++) {
            const double b1 = b->b->B1[p], b2 = b->b->two ? b->b->B2[p] : 0.0;
            double s1 = 0.0, s2 = 0.0;
            for (int j = RT_SER - 1; j >= 0; j--) {   /* smallest terms first */
                s1 += c->S[k][j][0] * e[p][j];
                s2 += c->S[k][j][1] * e[p][j];
            }
            g1 += b1 * s1 - b2 * s2;
            g2 += b1 * s2 + b2 * s1;
        }
        if (b->b->two) {
            double x1 = m->d.x[i], x2 = m->d.x[i + 1];
            m->d.x[i] = c->E[k][0] * x1 - c->E[k][1] * x2 + g1;
            m->d.x[i + 1] = c->E[k][0] * x2 + c->E[k][1] * x1 + g2;
        } else {
            m->d.x[i] = c->E[k][0] * m->d.x[i] + g1;
        }
    }
    sched_end(m, h);
    return RT_OK;
}

/* the scheduled step, each port's e_p = F_p - Fm_p in closed form: the quadratic
 * p0 + p1 s + p2 s^2 solving (D + wc)^2 e = F'' + 2 wc F' (0 for a held force), minus
 * (d0 + q s) e^{-wc s} */
static int sched_step(rt_instance *m, double h)
{
    const rt_coeffs *c = coeffs(m, h);
    const double wc = m->wc;
    double P0[RT_NP], P1[RT_NP], P2[RT_NP], D0[RT_NP], Q[RT_NP];
    int cubic = 0;
    for (int p = 0; p < RT_NP; p++)
        cubic = cubic || m->d.u[1][p] != 0.0 || m->d.u[2][p] != 0.0 || m->d.u[3][p] != 0.0;
    if (cubic && wc * h < RT_SER_WCH)
        return sched_series(m, c, h);
    for (int p = 0; p < RT_NP; p++) {
        const double u0 = m->d.u[0][p], u1 = m->d.u[1][p], u2 = m->d.u[2][p];
        const double u3 = m->d.u[3][p];
        const double p2 = cubic ? u3 / wc : 0.0;
        const double p1 = cubic ? (2.0 * wc * u2 - 3.0 * u3) / (wc * wc) : 0.0;
        const double p0 = cubic ? (u2 + 2.0 * wc * u1 - 2.0 * p2 - 2.0 * wc * p1) / (wc * wc)
                                : 0.0;
        const double d0 = m->d.xf[2 * p] - u0 + p0, v0 = m->d.xf[2 * p + 1];
        const double q = v0 - u1 + p1 + wc * d0;
        const double F1 = u0 + h * (u1 + h * (0.5 * u2 + h * u3 / 6.0));   /* F, F' at the end */
        const double dF1 = u1 + h * (u2 + 0.5 * h * u3);
        P0[p] = p0, P1[p] = p1, P2[p] = p2, D0[p] = d0, Q[p] = q;
        /* the filter: Fm = F - e, Fm' = F' - e' at the end */
        if (c->ef == 0.0) {   /* q h may overflow */
            m->d.xf[2 * p] = F1 - (p0 + h * (p1 + h * p2));
            m->d.xf[2 * p + 1] = dF1 - (p1 + h * (2.0 * p2));   /* h (2 p2): 2 h overflows
                                                                 * near the largest double */
        } else {
            m->d.xf[2 * p] = F1 - (p0 + h * (p1 + h * p2)) + (d0 + q * h) * c->ef;
            m->d.xf[2 * p + 1] = dF1 - (p1 + h * (2.0 * p2)) + (q - wc * (d0 + q * h)) * c->ef;
        }
    }
    for (int k = 0; k < m->n_blk; k++) {
        const rt_blk *e = &m->blk[k];
        const int i = e->i;
        double g1 = 0.0, g2 = 0.0;
        for (int p = 0; p < RT_NP; p++) {
            g1 += c->G[k][p][0][0] * D0[p] + c->G[k][p][1][0] * Q[p];
            g2 += c->G[k][p][0][1] * D0[p] + c->G[k][p][1][1] * Q[p];
            if (cubic) {
                const double b1 = e->b->B1[p], b2 = e->b->two ? e->b->B2[p] : 0.0;
                const double s1 = c->S[k][0][0] * P0[p] + c->S[k][1][0] * P1[p]
                    + c->S[k][2][0] * 2.0 * P2[p];
                const double s2 = c->S[k][0][1] * P0[p] + c->S[k][1][1] * P1[p]
                    + c->S[k][2][1] * 2.0 * P2[p];
                g1 -= b1 * s1 - b2 * s2;
                g2 -= b1 * s2 + b2 * s1;
            }
        }
        if (e->b->two) {
            double x1 = m->d.x[i], x2 = m->d.x[i + 1];
            m->d.x[i] = c->E[k][0] * x1 - c->E[k][1] * x2 - g1;
            m->d.x[i + 1] = c->E[k][0] * x2 + c->E[k][1] * x1 - g2;
        } else {
            m->d.x[i] = c->E[k][0] * m->d.x[i] - g1;
        }
    }
    sched_end(m, h);
    return RT_OK;
}

/* outputs at the end of a scheduled step (their direct term: the forces there) and the
 * out-of-range warning */
static void sched_end(rt_instance *m, double h)
{
    const rt_pad *pad = m->pad;
    double u0[RT_NP];
    for (int p = 0; p < RT_NP; p++) {
        const double u1 = m->d.u[1][p], u2 = m->d.u[2][p], u3 = m->d.u[3][p];
        u0[p] = m->d.u[0][p];
        m->d.u[0][p] = u0[p] + h * (u1 + h * (0.5 * u2 + h * u3 / 6.0));
    }
    rt_sched_outputs(m);
    for (int p = 0; p < RT_NP; p++) {
        const double Fm = m->d.xf[2 * p];
        m->d.u[0][p] = u0[p];
        if (!m->d.warned && (Fm < pad->load_min || Fm > pad->load_max)) {
            m->d.warned = 1;
            if (RT_NP == 1)
                rt_log(m, RT_WARNING, "logStatusWarning",
                       "load-scheduled: the filtered load %.6g N at t = %.9g s left the range "
                       "pad '%s' serves (%.6g to %.6g N): the blend stays at the end fit "
                       "(warned once)", Fm, m->d.time + h, pad->pad, pad->load_min,
                       pad->load_max);
            else
                rt_log(m, RT_WARNING, "logStatusWarning",
                       "load-scheduled: the filtered load %.6g N of wheel %d at t = %.9g s "
                       "left the range pad '%s' serves (%.6g to %.6g N): the blend stays at "
                       "the end fit and the static curve is extended linearly (warned once)",
                       Fm, p + 1, m->d.time + h, pad->pad, pad->load_min, pad->load_max);
        }
    }
}

int rt_do_step(rt_instance *m, double t, double h)
{
    const rt_coeffs *c;
    double u[4][RT_NP], ub[RT_NP][4][2], y[RT_MODELS][RT_NP], v[RT_MODELS][RT_NP];
    double x0[RT_NX_ALL], disp[RT_NP], vel[RT_NP];
    int held = 1, rest = 1, s = check_step(m, t, h);
    if (s != RT_OK)
        return s;
    if (m->scheduled) {
        s = sched_step(m, h);
        m->d.time = t + h;
        return s;
    }
    c = coeffs(m, h);
    memcpy(x0, m->d.x, sizeof x0);
    for (int p = 0; p < RT_NP; p++) {
        u[0][p] = m->d.u[0][p] - m->F[p];
        if (u[0][p] != 0.0)
            rest = 0;
        for (int k = 1; k < 4; k++) {
            u[k][p] = m->d.u[k][p];
            if (u[k][p] != 0.0)
                held = 0;
        }
        for (int k = 0; k < 4; k++)   /* each input twice: the lanes of the gains' (re, im) */
            ub[p][k][0] = ub[p][k][1] = u[k][p];
    }
    /* the blocks of each active fit in turn (rt_activate appends them fit by fit), its outputs
     * summed in locals that stay in registers: the same sums, in the same order */
    for (int r = 0, k = 0; r < m->n_models; r++) {
        double yr[RT_NP], vr[RT_NP];
        for (int p = 0; p < RT_NP; p++)
            yr[p] = vr[p] = 0.0;
        for (; k < m->n_blk && m->blk[k].model == r; k++) {
            const rt_blk *e = &m->blk[k];
            const rt_block *b = e->b;
            const int i = e->i;
            double g[2] = {0.0, 0.0}, g1, g2;
            if (!held) {   /* (re, im) side by side: the same sums, two lanes */
                for (int p = 0; p < RT_NP; p++)
                    for (int q = 0; q < 2; q++)
                        g[q] += c->G[k][p][0][q] * ub[p][0][q] + c->G[k][p][1][q] * ub[p][1][q]
                            + c->G[k][p][2][q] * ub[p][2][q] + c->G[k][p][3][q] * ub[p][3][q];
            } else if (!rest) {   /* rest: the free response, no input term */
                for (int p = 0; p < RT_NP; p++)
                    for (int q = 0; q < 2; q++)
                        g[q] += c->G[k][p][0][q] * ub[p][0][q];
            }
            g1 = g[0], g2 = g[1];
            if (b->two) {
                double x1 = m->d.x[i], x2 = m->d.x[i + 1];
                double n1 = c->E[k][0] * x1 - c->E[k][1] * x2 + g1;
                double n2 = c->E[k][0] * x2 + c->E[k][1] * x1 + g2;
                m->d.x[i] = n1;
                m->d.x[i + 1] = n2;
                for (int p = 0; p < RT_NP; p++) {
                    yr[p] += b->C1[p] * n1 + b->C2[p] * n2;
                    vr[p] += e->CAt[0][p] * n1 + e->CAt[1][p] * n2;
                }
            } else {
                double n1 = c->E[k][0] * m->d.x[i] + g1;
                m->d.x[i] = n1;
                for (int p = 0; p < RT_NP; p++) {
                    yr[p] += b->C1[p] * n1;
                    vr[p] += e->CAt[0][p] * n1;
                }
            }
        }
        for (int p = 0; p < RT_NP; p++)
            y[r][p] = yr[p], v[r][p] = vr[p];
    }
    for (int p = 0; p < RT_NP; p++) {
        disp[p] = vel[p] = 0.0;
        for (int r = 0; r < m->n_models; r++) {
            double vr = v[r][p];
            /* velocity at the end of the step: the forces there are the cubics' end values */
            for (int q = 0; q < RT_NP; q++)
                vr += m->CB[r][p][q] * (u[0][q] + h * (u[1][q] + h * (0.5 * u[2][q]
                                                                     + h * u[3][q] / 6.0)));
            disp[p] += m->weight[r] * y[r][p];
            vel[p] += m->weight[r] * vr;
        }
        disp[p] += m->w0[p];
        if (!isfinite(disp[p]) || !isfinite(vel[p])) {
            /* only a force that is not held can do this: its cubic overflows over h */
            memcpy(m->d.x, x0, sizeof x0);
            rt_log(m, RT_DISCARD, "logStatusDiscard",
                   "doStep refused: over a step of %g s the force's Taylor cubic "
                   "(contact_force_rate, _rate2, _rate3) gives a non-finite state; take "
                   "shorter steps or hold the force", h);
            return RT_DISCARD;
        }
    }
    memcpy(m->d.disp, disp, sizeof disp);
    memcpy(m->d.vel, vel, sizeof vel);
    m->d.time = t + h;
    return RT_OK;
}
