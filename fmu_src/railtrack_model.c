/* RailTrack native FMU: the track model (see railtrack_model.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>   /* vsnprintf into the instance's buffer on refusals only: no I/O */
#include <string.h>

#define RT_FITS_DATA
#include "railtrack_model.h"
#include "railtrack_phi.h"

static const char RT_SERIAL_MAGIC[8] = {'R', 'T', 'R', 'K', 'S', 'T', '0', '2'};

void rt_log(rt_instance *m, int status, const char *category, const char *fmt, ...)
{
    va_list args;
    if (!m->log)
        return;
    va_start(args, fmt);
    vsnprintf(m->msg, sizeof m->msg, fmt, args);
    va_end(args);
    m->log(m->log_ctx, status, category, m->msg);
}

/* ---- the pads' grids: blend weights and the static curve ------------------------------ */

static int find_pad(const char *name)
{
    for (int i = 0; i < RT_N_PADS; i++)
        if (strcmp(RT_PADS[i].pad, name) == 0)
            return i;
    return -1;
}

#if RT_MAX_GRID > 1
/* interval j (0-based within the pad) holding F: the last grid load <= F, within 0..count-2 */
static int interval(const rt_pad *pad, double F)
{
    const rt_fit *g = &RT_FITS[pad->first];
    int lo = 0, hi = pad->count;      /* bisect_right: first index with load > F */
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (F < g[mid].static_load)
            hi = mid;
        else
            lo = mid + 1;
    }
    lo -= 1;
    if (lo > pad->count - 2)
        lo = pad->count - 2;
    return lo < 0 ? 0 : lo;
}
#endif

/* railtrack.loadfits.blend_weights: (j, lam), lam linear in sqrt(F - o_j), clipped to [0, 1]
 * (a pad with one fit, as every multi-port FMU's: j = 0, lam = 0) */
static int blend(const rt_pad *pad, double F, double *lam)
{
#if RT_MAX_GRID > 1
    if (pad->count >= 2) {
        const rt_fit *g = &RT_FITS[pad->first];
        const int j = interval(pad, F);
        const double o = g[j].origin;
        const double ra = sqrt(g[j].static_load - o), rb = sqrt(g[j + 1].static_load - o);
        const double l = (sqrt(F - o > 0.0 ? F - o : 0.0) - ra) / (rb - ra);
        *lam = l < 0.0 ? 0.0 : (l > 1.0 ? 1.0 : l);
        return j;
    }
#endif
    (void)pad;
    (void)F;
    *lam = 0.0;
    return 0;
}

/* w0(F) of port p and (slope != NULL) dw0/dF: cubic Hermite through the grid's w0 with the
 * slopes dw0/dF, linear outside (railtrack.loadfits.LoadFits.static_deflection; several
 * wheels: every wheel at F, railtrack.statespace.bogieloadfits) */
static double static_curve(const rt_pad *pad, double F, int p, double *slope)
{
    const rt_fit *g = &RT_FITS[pad->first];
#if RT_MAX_GRID > 1
    const int n = pad->count;
    if (n >= 2) {
        int j;
        double a, h, t, t2, t3;
        if (F < g[0].static_load || F > g[n - 1].static_load) {
            const rt_fit *e = F < g[0].static_load ? &g[0] : &g[n - 1];
            if (slope)
                *slope = e->static_compliance[p];
            return e->static_deflection[p] + e->static_compliance[p] * (F - e->static_load);
        }
        j = interval(pad, F);
        a = g[j].static_load;
        h = g[j + 1].static_load - a;
        t = (F - a) / h;
        if (slope)
            *slope = ((6.0 * t * t - 6.0 * t) * g[j].static_deflection[p]
                      + (3.0 * t * t - 4.0 * t + 1.0) * h * g[j].static_compliance[p]
                      + (6.0 * t - 6.0 * t * t) * g[j + 1].static_deflection[p]
                      + (3.0 * t * t - 2.0 * t) * h * g[j + 1].static_compliance[p]) / h;
        if (t == 0.0)
            return g[j].static_deflection[p];     /* a grid load: its w0 exactly */
        if (t == 1.0)
            return g[j + 1].static_deflection[p];
        t2 = t * t;
        t3 = t2 * t;
        return (2.0 * t3 - 3.0 * t2 + 1.0) * g[j].static_deflection[p]
            + (t3 - 2.0 * t2 + t) * h * g[j].static_compliance[p]
            + (3.0 * t2 - 2.0 * t3) * g[j + 1].static_deflection[p]
            + (t3 - t2) * h * g[j + 1].static_compliance[p];
    }
#endif
    (void)F;
    if (slope)
        *slope = 0.0;
    return g[0].static_deflection[p];
}

/* the fits of the fixed-load blend at F: *first (RT_FITS index), count 1 or 2, weights */
static int fixed_blend(const rt_pad *pad, double F, int *first, double weight[2])
{
    double lam;
    int j = blend(pad, F, &lam);
    if (lam == 0.0 || lam == 1.0) {
        *first = pad->first + j + (lam == 1.0 ? 1 : 0);
        weight[0] = 1.0;
        weight[1] = 0.0;
        return 1;
    }
    *first = pad->first + j;
    weight[0] = 1.0 - lam;
    weight[1] = lam;
    return 2;
}

/* each wheel's static load, N: static_load[j], or static_load where it is 0 */
static void wheel_loads(const rt_instance *m, double L[RT_NP])
{
    for (int p = 0; p < RT_NP; p++)
        L[p] = RT_NP > 1 && m->d.loads[p] != 0.0 ? m->d.loads[p] : m->d.static_load;
}

#if RT_NP > 1
#define RT_SPREAD_MAX 0.25   /* per-wheel loads: within +-25 % of their mean */

/* the static matrix S (m/N) of the blend at the common load F: the fits' -C A^-1 B, weighted
 * (a 2x2 block [[a, b], [-b, a]] x = -B: x = -[[a, -b], [b, a]] B / (a^2 + b^2)) */
static void static_matrix(const rt_pad *pad, double F, double S[RT_NP][RT_NP])
{
    int first, n;
    double w[2];
    n = fixed_blend(pad, F, &first, w);
    for (int p = 0; p < RT_NP; p++)
        for (int q = 0; q < RT_NP; q++)
            S[p][q] = 0.0;
    for (int s = 0; s < n; s++) {
        const rt_fit *f = &RT_FITS[first + s];
        for (int k = 0; k < f->n_blocks; k++) {
            const rt_block *b = &f->blocks[k];
            for (int q = 0; q < RT_NP; q++) {
                double x1, x2 = 0.0;
                if (b->two) {
                    const double r = b->a * b->a + b->b * b->b;
                    x1 = -(b->a * b->B1[q] - b->b * b->B2[q]) / r;
                    x2 = -(b->b * b->B1[q] + b->a * b->B2[q]) / r;
                } else {
                    x1 = -b->B1[q] / b->a;
                }
                for (int p = 0; p < RT_NP; p++)
                    S[p][q] += w[s] * (b->C1[p] * x1 + (b->two ? b->C2[p] * x2 : 0.0));
            }
        }
    }
}
#endif

/* static deflections (m) under the per-wheel loads L: w0_p(F_p) of the static curve plus the
 * other wheels' differences F_q - F_p through (S_pq(F_p) + S_pq(Fm)) / 2 (railtrack_model.h) */
static void wheel_deflections(const rt_pad *pad, const double L[RT_NP], double w0[RT_NP])
{
#if RT_NP > 1
    double Fm = 0.0, Sm[RT_NP][RT_NP], Sp[RT_NP][RT_NP];
    int equal = 1;
    for (int p = 0; p < RT_NP; p++) {
        Fm += L[p];
        equal = equal && L[p] == L[0];
    }
    if (!equal) {
        static_matrix(pad, Fm / RT_NP, Sm);
        for (int p = 0; p < RT_NP; p++) {
            double w = static_curve(pad, L[p], p, NULL);
            static_matrix(pad, L[p], Sp);
            for (int q = 0; q < RT_NP; q++)
                if (q != p)
                    w += 0.5 * (Sp[p][q] + Sm[p][q]) * (L[q] - L[p]);
            w0[p] = w;
        }
        return;
    }
#endif
    for (int p = 0; p < RT_NP; p++)
        w0[p] = static_curve(pad, L[0], p, NULL);
}

/* the pad and load the calculated parameters describe: the selected ones, else the pad set
 * (or the default) at static_load clamped to its range */
static const rt_pad *shown_pad(const rt_instance *m, double *F)
{
    const rt_pad *pad = m->pad;
    if (pad) {
        *F = m->d.static_load;
        return pad;
    }
    {
        int i = find_pad(m->d.pad);
        pad = &RT_PADS[i < 0 ? RT_DEFAULT_PAD : i];
    }
    *F = m->d.static_load;
    if (!(*F >= pad->load_min && *F <= pad->load_max))
        *F = pad->nominal;
    return pad;
}

/* the static deflection of port p that the calculated parameters show: the active one, else
 * under the loads set so far (the common static curve at F where they are not served) */
static double shown_deflection(const rt_instance *m, const rt_pad *pad, double F, int p)
{
    double L[RT_NP], w[RT_NP];
    if (m->pad)
        return m->w0[p];
    wheel_loads(m, L);
    for (int q = 0; q < RT_NP; q++)
        if (!(L[q] >= pad->load_min && L[q] <= pad->load_max) || pad->count < 2)
            return static_curve(pad, F, p, NULL);
    wheel_deflections(pad, L, w);
    return w[p];
}

static int blend_order(const rt_pad *pad, double F)
{
    int first, n;
    double w[2];
    n = fixed_blend(pad, F, &first, w);
#if RT_MAX_GRID > 1
    if (n == 2)
        return RT_FITS[first].order + RT_FITS[first + 1].order;
#else
    (void)n;
#endif
    return RT_FITS[first].order;
}

int rt_port_vr(unsigned vr, int *port)
{
    static const int legacy[RT_VR_PORTS] = {RT_P_FORCE, RT_P_DISP, RT_P_VEL, -1, -1, -1, -1,
                                            -1, -1, -1, RT_P_RATE1, RT_P_RATE2, RT_P_RATE3};
    static const int flows[6] = {RT_P_FORCE, RT_P_DISP, RT_P_VEL, RT_P_RATE1, RT_P_RATE2,
                                 RT_P_RATE3};
    unsigned k;
    *port = 0;
    if (vr < RT_VR_PORTS)
        return legacy[vr];
    if (RT_NP < 2 || vr >= RT_VR_TIME)
        return -1;
    k = vr - RT_VR_PORTS;
    if (k < (unsigned)RT_NP) {
        *port = (int)k;
        return RT_P_POSITION;
    }
    if (k < 2u * RT_NP) {
        *port = (int)(k - RT_NP);
        return RT_P_DEFLECTION;
    }
    k -= 2u * RT_NP;
    *port = 1 + (int)(k / 6);
    return flows[k % 6];
}

void rt_init(rt_instance *m, rt_log_fn log, void *log_ctx, int me)
{
    const rt_pad *pad = &RT_PADS[RT_DEFAULT_PAD];
    memset(m, 0, sizeof *m);
    m->log = log;
    m->log_ctx = log_ctx;
    m->me = me;
    strcpy(m->d.pad, pad->pad);
    m->d.pad_index = -1;
    m->d.static_load = pad->nominal;
    m->d.filter_hz = 0.0;
    for (int p = 0; p < RT_NP; p++) {
        m->d.u[0][p] = pad->nominal;
        m->d.disp[p] = static_curve(pad, pad->nominal, p, NULL);
    }
    m->d.phase = RT_INSTANTIATED;
    m->pad = NULL;
    m->key[0] = -1.0;
    for (int i = 0; i < RT_CACHE; i++)
        m->cache[i].h = -1.0;
}

/* derived data of d.pad_index, d.static_load, d.filter_hz: the active fits, their blocks,
 * C A and C B, the static deflection; the coefficient cache is cleared */
static void activate(rt_instance *m)
{
    const rt_pad *pad = &RT_PADS[m->d.pad_index];
    double F = 0.0, L[RT_NP];
    int off = 0;
    int equal = 1;
    wheel_loads(m, L);
    for (int p = 0; p < RT_NP; p++) {
        F += L[p];
        equal = equal && L[p] == L[0];
        m->F[p] = L[p];
        m->key_loads[p] = m->d.loads[p];
    }
    F = equal ? L[0] : F / RT_NP;   /* the dynamics: the common load at the mean */
    m->pad = pad;
    m->scheduled = m->d.filter_hz > 0.0;
    m->wc = m->scheduled ? 2.0 * acos(-1.0) * m->d.filter_hz : 0.0;   /* rad/s */
    if (m->scheduled) {
        m->first = pad->first;
        m->n_models = pad->count;
        for (int k = 0; k < RT_MODELS; k++)
            m->weight[k] = 0.0;
    } else {
        double w[2];
        m->n_models = fixed_blend(pad, F, &m->first, w);
        m->weight[0] = w[0];
        m->weight[1] = w[1];
    }
    m->order = blend_order(pad, F);
    wheel_deflections(pad, L, m->w0);
    memset(m->CB, 0, sizeof m->CB);
    m->n_blk = 0;
    for (int s = 0; s < m->n_models; s++) {
        const rt_fit *f = &RT_FITS[m->first + s];
        for (int k = 0; k < f->n_blocks; k++) {
            const rt_block *b = &f->blocks[k];
            rt_blk *e = &m->blk[m->n_blk++];
            e->b = b;
            e->model = s;
            e->i = off + b->index;
            for (int p = 0; p < RT_NP; p++) {
                if (b->two) {
                    /* x1' = a x1 + b x2, x2' = -b x1 + a x2 */
                    e->CA[p][0] = b->C1[p] * b->a - b->C2[p] * b->b;
                    e->CA[p][1] = b->C1[p] * b->b + b->C2[p] * b->a;
                    for (int q = 0; q < RT_NP; q++)
                        m->CB[s][p][q] += b->C1[p] * b->B1[q] + b->C2[p] * b->B2[q];
                } else {
                    e->CA[p][0] = b->C1[p] * b->a;
                    e->CA[p][1] = 0.0;
                    for (int q = 0; q < RT_NP; q++)
                        m->CB[s][p][q] += b->C1[p] * b->B1[q];
                }
                e->CAt[0][p] = e->CA[p][0];
                e->CAt[1][p] = e->CA[p][1];
            }
        }
        off += f->order;
    }
    m->key[0] = (double)m->d.pad_index;
    m->key[1] = m->d.static_load;
    m->key[2] = m->d.filter_hz;
    for (int i = 0; i < RT_CACHE; i++)
        m->cache[i].h = -1.0;
}

static void sched_outputs(rt_instance *m);

int rt_select(rt_instance *m)
{
    int pi;
    const rt_pad *pad;
    double F = m->d.static_load;
    if (m->d.pad_too_long) {
        rt_log(m, RT_ERROR, "logStatusError",
               "unknown pad (name longer than %d characters); allowed: %s", RT_PAD_LEN - 1,
               RT_PAD_NAMES);
        return RT_ERROR;
    }
    pi = find_pad(m->d.pad);
    if (pi < 0) {
        rt_log(m, RT_ERROR, "logStatusError", "unknown pad '%s'; allowed: %s", m->d.pad,
               RT_PAD_NAMES);
        return RT_ERROR;
    }
    pad = &RT_PADS[pi];
    if (!isfinite(F)) {
        rt_log(m, RT_ERROR, "logStatusError", "static_load must be finite, got %g N", F);
        return RT_ERROR;
    }
    if (pad->count < 2) {
        /* one fit: its load only */
        if (!(fabs(F - pad->nominal) <= 1e-9 * pad->nominal)) {
            rt_log(m, RT_ERROR, "logStatusError",
                   "static_load = %.17g N is outside the loads this FMU serves (%.17g to "
                   "%.17g N)", F, RT_STATIC_LOAD_MIN, RT_STATIC_LOAD_MAX);
            return RT_ERROR;
        }
        F = m->d.static_load = pad->nominal;
    } else if (!(F >= pad->load_min && F <= pad->load_max)) {
        rt_log(m, RT_ERROR, "logStatusError",
               "static_load = %.17g N is outside the loads pad '%s' serves: allowed %.17g "
               "to %.17g N (every pad: %.17g to %.17g N)", F, pad->pad, pad->load_min,
               pad->load_max, RT_STATIC_LOAD_MIN, RT_STATIC_LOAD_MAX);
        return RT_ERROR;
    }
#if RT_NP > 1
    {
        double L[RT_NP], Fm = 0.0, dev = 0.0;
        int worst = 0;
        wheel_loads(m, L);
        for (int p = 0; p < RT_NP; p++) {
            const int ok = pad->count < 2 ? fabs(L[p] - pad->nominal) <= 1e-9 * pad->nominal
                                          : L[p] >= pad->load_min && L[p] <= pad->load_max;
            if (!ok) {
                rt_log(m, RT_ERROR, "logStatusError",
                       "static_load[%d] = %.17g N is outside the range this multi-port FMU "
                       "serves: allowed %.6g to %.6g N (0: the common static_load)", p + 1,
                       L[p], pad->count < 2 ? pad->nominal : pad->load_min,
                       pad->count < 2 ? pad->nominal : pad->load_max);
                return RT_ERROR;
            }
            Fm += L[p];
        }
        Fm /= RT_NP;
        for (int p = 0; p < RT_NP; p++)
            if (fabs(L[p] - Fm) > dev) {
                dev = fabs(L[p] - Fm);
                worst = p;
            }
        if (dev <= RT_SPREAD_MAX * Fm * (1.0 + 1e-12) && pad->count >= 2) {
            /* the served range ends at the largest wheel's deflection there */
            double w[RT_NP], limit = 0.0;
            int j = 0;
            wheel_deflections(pad, L, w);
            for (int p = 0; p < RT_NP; p++) {
                const double e = static_curve(pad, pad->load_max, p, NULL);
                limit = e > limit ? e : limit;
                j = w[p] > w[j] ? p : j;
            }
            if (w[j] > limit * (1.0 + 1e-12)) {
                rt_log(m, RT_ERROR, "logStatusError",
                       "static_load[%d] = %.17g N gives a static rail deflection of %.6g mm "
                       "at wheel %d, beyond the largest this FMU serves (%.6g mm, where the "
                       "range ends: the pad's applicability limit)", j + 1, L[j], w[j] * 1e3,
                       j + 1, limit * 1e3);
                return RT_ERROR;
            }
        }
        if (dev > RT_SPREAD_MAX * Fm * (1.0 + 1e-12)) {
            rt_log(m, RT_ERROR, "logStatusError",
                   "static_load[%d] = %.17g N differs from the wheels' mean load %.6g N by "
                   "%.4g %%: the per-wheel loads must lie within +-%g %% of their mean "
                   "(allowed %.6g to %.6g N)", worst + 1, L[worst], Fm, 100.0 * dev / Fm,
                   100.0 * RT_SPREAD_MAX, (1.0 - RT_SPREAD_MAX) * Fm,
                   (1.0 + RT_SPREAD_MAX) * Fm);
            return RT_ERROR;
        }
    }
#endif
    if (!(m->d.filter_hz >= 0.0 && m->d.filter_hz <= RT_FILTER_MAX)) {
        rt_log(m, RT_ERROR, "logStatusError",
               "load_filter_frequency = %g Hz is outside its range: allowed 0 to %g Hz",
               m->d.filter_hz, RT_FILTER_MAX);
        return RT_ERROR;
    }
    if (RT_NP > 1 && m->d.filter_hz > 0.0 && pad->count < 2) {
        rt_log(m, RT_ERROR, "logStatusError",
               "load_filter_frequency = %g Hz: this multi-port FMU was built without a load "
               "grid (its fixed load only); allowed: 0", m->d.filter_hz);
        return RT_ERROR;
    }
#if RT_NXF == 0
    if (m->me && m->d.filter_hz > 0.0) {
        rt_log(m, RT_ERROR, "logStatusError",
               "load_filter_frequency = %g Hz: model exchange supports only 0 (the fixed-load "
               "model at static_load); the load-scheduled model is co-simulation only in this "
               "build%s", m->d.filter_hz, RT_NP == 1 ? " (build-fmu --model-exchange-load-"
               "filter builds it into model exchange)" : " (every multi-port build)");
        return RT_ERROR;
    }
#endif
    for (int k = 0; k < 4; k++)
        for (int p = 0; p < RT_NP; p++)
            if (!isfinite(m->d.u[k][p])) {
                static const char *const names[4] = {"contact_force", "contact_force_rate",
                                               "contact_force_rate2", "contact_force_rate3"};
                if (RT_NP == 1)
                    rt_log(m, RT_ERROR, "logStatusError", "%s must be finite, got %g",
                           names[k], m->d.u[k][p]);
                else
                    rt_log(m, RT_ERROR, "logStatusError", "%s[%d] must be finite, got %g",
                           names[k], p + 1, m->d.u[k][p]);
                return RT_ERROR;
            }
    {
        double L[RT_NP];
        wheel_loads(m, L);
        for (int p = 0; p < RT_NP; p++)
            if (!m->d.force_set[p])
                m->d.u[0][p] = L[p];   /* never set: at rest in equilibrium under its load */
    }
    m->d.pad_index = pi;
    if (m->key[0] != (double)pi || m->key[1] != F || m->key[2] != m->d.filter_hz
        || memcmp(m->key_loads, m->d.loads, sizeof m->key_loads) || !m->pad) {
        activate(m);
        memset(m->d.x, 0, sizeof m->d.x);
        for (int p = 0; p < RT_NP; p++) {   /* each filter at rest at its wheel's load */
            m->d.xf[2 * p] = m->F[p];
            m->d.xf[2 * p + 1] = 0.0;
        }
        m->d.warned = 0;
    }
    if (m->scheduled)
        sched_outputs(m);
    else
        rt_me_outputs(m);
#if RT_NP > 1
    for (int p = 1; p < RT_NP; p++)
        if (m->F[p] != m->F[0]) {   /* what the dynamics are (docs/loads-and-wheels.md) */
            double Fm = 0.0;
            for (int q = 0; q < RT_NP; q++)
                Fm += m->F[q] / RT_NP;
            rt_log(m, RT_WARNING, "logStatusWarning",
                   "per-wheel loads: the dynamic model is the common-load one at their mean "
                   "%.6g N (its error against the receptance matrix under the unequal loads "
                   "grows with their spread, most near the zone transitions: see the "
                   "documentation); the static deflections are per wheel", Fm);
            break;
        }
#endif
    return RT_OK;
}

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
 * ports: wheel_deflections at the Fm_p, its rate by the static matrix at the mean) */
static void sched_outputs(rt_instance *m)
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
    j = blend(pad, Fm, &lam);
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
        wheel_deflections(pad, Fb, w0);
        static_matrix(pad, Fm, S);
        for (int p = 0; p < RT_NP; p++) {
            dw0[p] = 0.0;
            for (int q = 0; q < RT_NP; q++)
                dw0[p] += S[p][q] * m->d.xf[2 * q + 1];
        }
    }
#else
    {
        double slope;
        w0[0] = static_curve(pad, Fm, 0, &slope);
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
    sched_outputs(m);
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
    /* the blocks of each active fit in turn (activate appends them fit by fit), its outputs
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

/* ---- model exchange ------------------------------------------------------------------- */

void rt_me_outputs(rt_instance *m)
{
    if (!m->pad) {
        double F;
        const rt_pad *pad = shown_pad(m, &F);
        for (int p = 0; p < RT_NP; p++) {
            m->d.disp[p] = shown_deflection(m, pad, F, p);
            m->d.vel[p] = 0.0;
        }
        return;
    }
    if (m->scheduled) {
        sched_outputs(m);
        return;
    }
    for (int p = 0; p < RT_NP; p++) {
        double y[RT_MODELS], v[RT_MODELS], disp = 0.0, vel = 0.0;
        for (int r = 0; r < m->n_models; r++)
            y[r] = v[r] = 0.0;
        for (int k = 0; k < m->n_blk; k++) {
            const rt_blk *e = &m->blk[k];
            const int i = e->i, r = e->model;
            v[r] += e->CA[p][0] * m->d.x[i];
            y[r] += e->b->C1[p] * m->d.x[i];
            if (e->b->two) {
                v[r] += e->CA[p][1] * m->d.x[i + 1];
                y[r] += e->b->C2[p] * m->d.x[i + 1];
            }
        }
        for (int r = 0; r < m->n_models; r++) {
            for (int q = 0; q < RT_NP; q++)
                v[r] += m->CB[r][p][q] * (m->d.u[0][q] - m->F[q]);
            disp += m->weight[r] * y[r];
            vel += m->weight[r] * v[r];
        }
        m->d.disp[p] = m->w0[p] + disp;
        m->d.vel[p] = vel;
    }
}

/* model exchange states: the modal states d.x (fixed load: the blend's; scheduled: every
 * grid fit's), then, one wheel, the filter's Fm and Fm' (d.xf) */
#define RT_NXM (RT_NX - RT_NXF)

static double me_state(const rt_instance *m, int i)
{
#if RT_NXF > 0
    if (i >= RT_NXM)
        return m->d.xf[i - RT_NXM];
#endif
    return m->d.x[i];
}

void rt_get_states(rt_instance *m, double *x)
{
    for (int i = 0; i < RT_NXM; i++)
        x[i] = m->d.x[i];
    for (int i = RT_NXM; i < RT_NX; i++)
        x[i] = m->d.xf[i - RT_NXM];
}

void rt_set_states(rt_instance *m, const double *x)
{
    for (int i = 0; i < RT_NXM; i++)
        m->d.x[i] = x[i];
    for (int i = RT_NXM; i < RT_NX; i++)
        m->d.xf[i - RT_NXM] = x[i];
}

/* nominal magnitudes for a host's error control: 1 for the modal states, the static load
 * (N, N/s) for the filter's */
void rt_state_nominals(const rt_instance *m, double *x)
{
    for (int i = 0; i < RT_NX; i++)
        x[i] = i < RT_NXM ? 1.0 : m->d.static_load;
}

/* scheduled: every grid fit on e_p = F_p - Fm_p, each port's filter
 * Fm'' = wc^2 (F - Fm) - 2 wc Fm' (the co-simulation's model, railtrack_model.h) */
void rt_derivatives(const rt_instance *m, double *dx)
{
    double u0[RT_NP];
    for (int i = 0; i < RT_NX; i++)
        dx[i] = 0.0;
    if (!m->pad)
        return;
#if RT_NXF == 0
    if (m->scheduled)   /* co-simulation only: its states are not model-exchange states */
        return;
#endif
    for (int p = 0; p < RT_NP; p++)
        u0[p] = m->d.u[0][p] - (m->scheduled ? m->d.xf[2 * p] : m->F[p]);
#if RT_NXF > 0
    if (m->scheduled)
        for (int p = 0; p < RT_NP; p++) {
            dx[RT_NXM + 2 * p] = m->d.xf[2 * p + 1];
            dx[RT_NXM + 2 * p + 1] = m->wc * (m->wc * u0[p] - 2.0 * m->d.xf[2 * p + 1]);
        }
#endif
    for (int k = 0; k < m->n_blk; k++) {
        const rt_block *b = m->blk[k].b;
        const int i = m->blk[k].i;
        double s1 = b->B1[0] * u0[0], s2 = b->B2[0] * u0[0];
        for (int p = 1; p < RT_NP; p++) {
            s1 += b->B1[p] * u0[p];
            s2 += b->B2[p] * u0[p];
        }
        if (b->two) {
            dx[i] = b->a * m->d.x[i] + b->b * m->d.x[i + 1] + s1;
            dx[i + 1] = -b->b * m->d.x[i] + b->a * m->d.x[i + 1] + s2;
        } else {
            dx[i] = b->a * m->d.x[i] + s1;
        }
    }
}

/* ---- variables ------------------------------------------------------------------------ */

int rt_set_real(rt_instance *m, unsigned vr, double value)
{
    int port, kind = rt_port_vr(vr, &port);
    if (kind >= RT_P_FORCE && kind <= RT_P_RATE3) {
        m->d.u[kind][port] = value;
        if (kind == RT_P_FORCE)
            m->d.force_set[port] = 1;
        return RT_OK;
    }
    if (vr == RT_VR_STATIC_LOAD || (RT_NP == 1 && vr == RT_VR_FILTER)
        || (RT_NP > 1 && vr == RT_VR_PORT_FILTER)) {
        const int load = vr == RT_VR_STATIC_LOAD;
        if (m->d.phase >= RT_RUNNING) {
            rt_log(m, RT_ERROR, "logStatusError",
                   "%s is a fixed parameter: it cannot be set after initialisation "
                   "(kept %.17g %s)", load ? "static_load" : "load_filter_frequency",
                   load ? m->d.static_load : m->d.filter_hz, load ? "N" : "Hz");
            return RT_ERROR;
        }
        if (load)
            m->d.static_load = value;
        else
            m->d.filter_hz = value;
        return RT_OK;
    }
    if (RT_NP > 1 && vr >= RT_VR_WHEEL_LOAD && vr < RT_VR_LAST) {
        const unsigned p = vr - RT_VR_WHEEL_LOAD;
        if (m->d.phase >= RT_RUNNING) {
            rt_log(m, RT_ERROR, "logStatusError",
                   "static_load[%u] is a fixed parameter: it cannot be set after "
                   "initialisation (kept %.17g N)", p + 1, m->d.loads[p]);
            return RT_ERROR;
        }
        m->d.loads[p] = value;
        return RT_OK;
    }
    if (vr >= RT_VR_STATE0 && vr < RT_VR_END) {
        rt_log(m, RT_ERROR, "logStatusError",
               "value reference %u is a state or derivative: set states with "
               "SetContinuousStates", vr);
        return RT_ERROR;
    }
    if (vr < RT_VR_TIME) {
        if (RT_NP == 1)
            rt_log(m, RT_ERROR, "logStatusError",
                   "value reference %u is not a settable Real (inputs: 0, 10, 11, 12; "
                   "parameters: 4, 13)", vr);
        else
            rt_log(m, RT_ERROR, "logStatusError",
                   "value reference %u is not a settable Real (inputs: 0, 10, 11, 12; "
                   "parameters: 4, %d to %d)", vr, (int)RT_VR_WHEEL_LOAD, (int)RT_VR_PORT_FILTER);
        return RT_ERROR;
    }
    rt_log(m, RT_ERROR, "logStatusError", "unknown Real value reference %u", vr);
    return RT_ERROR;
}

int rt_get_real(rt_instance *m, unsigned vr, double *value)
{
    double F;
    const rt_pad *pad = shown_pad(m, &F);
    const rt_fit *f = &RT_FITS[pad->first];
    int port, kind = rt_port_vr(vr, &port);
    switch (kind) {
    case RT_P_FORCE: case RT_P_RATE1: case RT_P_RATE2: case RT_P_RATE3:
        *value = m->d.u[kind][port];
        return RT_OK;
    case RT_P_DISP:
        /* before exit-initialisation: at rest under the static_load set so far */
        *value = m->pad ? m->d.disp[port] : shown_deflection(m, pad, F, port);
        return RT_OK;
    case RT_P_VEL: *value = m->d.vel[port]; return RT_OK;
    case RT_P_POSITION: *value = f->position[port]; return RT_OK;
    case RT_P_DEFLECTION: *value = shown_deflection(m, pad, F, port); return RT_OK;
    default: break;
    }
    if ((RT_NP == 1 && vr == RT_VR_FILTER) || (RT_NP > 1 && vr == RT_VR_PORT_FILTER)) {
        *value = m->d.filter_hz;
        return RT_OK;
    }
    switch (vr) {
    case RT_VR_STATIC_LOAD: *value = m->d.static_load; return RT_OK;
    case RT_VR_STATIC_DEFLECTION: *value = shown_deflection(m, pad, F, 0); return RT_OK;
    case RT_VR_BAND_LOW: *value = f->band_low; return RT_OK;
    case RT_VR_BAND_HIGH: *value = f->band_high; return RT_OK;
    case RT_VR_TIME: *value = m->d.time; return RT_OK;
    default:
        if (RT_NP > 1 && vr >= RT_VR_WHEEL_LOAD && vr < RT_VR_LAST) {
            *value = m->d.loads[vr - RT_VR_WHEEL_LOAD];
            return RT_OK;
        }
        if (vr >= RT_VR_STATE0 && vr < RT_VR_END) {
            /* states and derivatives of the two blocks (RT_VR_STATE0, RT_VR_STATE1) */
            const int one = vr < RT_VR_STATE1;
            const unsigned base = one ? RT_VR_STATE0 : RT_VR_STATE1;
            const unsigned n = one ? RT_NX0 : RT_NX - RT_NX0, k = vr - base;
            const int i = (int)(k % n) + (one ? 0 : RT_NX0);
            if (k < n) {
                *value = me_state(m, i);
                return RT_OK;
            }
            {
                double dx[RT_NX];
                rt_derivatives(m, dx);
                *value = dx[i];
            }
            return RT_OK;
        }
        rt_log(m, RT_ERROR, "logStatusError", "unknown Real value reference %u", vr);
        return RT_ERROR;
    }
}

int rt_set_string(rt_instance *m, unsigned vr, const char *value)
{
    if (vr != RT_VR_PAD) {
        rt_log(m, RT_ERROR, "logStatusError",
               "value reference %u is not a settable String (pad: 3)", vr);
        return RT_ERROR;
    }
    if (m->d.phase >= RT_RUNNING) {
        rt_log(m, RT_ERROR, "logStatusError",
               "pad is a fixed parameter: it cannot be set after initialisation (kept '%s')",
               m->d.pad);
        return RT_ERROR;
    }
    if (!value) {
        rt_log(m, RT_ERROR, "logStatusError", "pad: NULL string");
        return RT_ERROR;
    }
    m->d.pad_too_long = strlen(value) >= RT_PAD_LEN;
    strncpy(m->d.pad, value, RT_PAD_LEN - 1);
    m->d.pad[RT_PAD_LEN - 1] = '\0';
    return RT_OK;
}

int rt_get_string(rt_instance *m, unsigned vr, const char **value)
{
    double F;
    const rt_fit *f = &RT_FITS[shown_pad(m, &F)->first];
    if (vr == RT_VR_PAD) {
        *value = m->d.pad;
        return RT_OK;
    }
    if (vr == RT_VR_DAMPING) {
        *value = f->damping;
        return RT_OK;
    }
    rt_log(m, RT_ERROR, "logStatusError", "unknown String value reference %u", vr);
    return RT_ERROR;
}

int rt_get_integer(rt_instance *m, unsigned vr, int *value)
{
    double F;
    const rt_pad *pad = shown_pad(m, &F);
    if (vr == RT_VR_ORDER) {
        *value = m->pad ? m->order : blend_order(pad, F);
        return RT_OK;
    }
    rt_log(m, RT_ERROR, "logStatusError", "unknown Integer value reference %u", vr);
    return RT_ERROR;
}

/* ---- FMU state ------------------------------------------------------------------------ */

int rt_set_state_data(rt_instance *m, const rt_data *d)
{
    if (d->pad_index >= RT_N_PADS || d->pad_index < -1
        || (d->pad_index >= 0 && !(isfinite(d->static_load) && d->filter_hz >= 0.0
                                   && d->filter_hz <= RT_FILTER_MAX))) {
        rt_log(m, RT_ERROR, "logStatusError", "FMU state is corrupt (pad index %d)",
               d->pad_index);
        return RT_ERROR;
    }
    m->d = *d;
    m->d.pad[RT_PAD_LEN - 1] = '\0';
    if (d->pad_index >= 0) {
        if (!m->pad || m->key[0] != (double)d->pad_index || m->key[1] != d->static_load
            || m->key[2] != d->filter_hz
            || memcmp(m->key_loads, d->loads, sizeof m->key_loads))
            activate(m);
    } else {
        m->pad = NULL;
        m->key[0] = -1.0;
    }
    return RT_OK;
}

size_t rt_serialized_size(void)
{
    return sizeof RT_SERIAL_MAGIC + sizeof(rt_data);
}

int rt_serialize(const rt_data *d, unsigned char *bytes, size_t size)
{
    if (size < rt_serialized_size())
        return RT_ERROR;
    memcpy(bytes, RT_SERIAL_MAGIC, sizeof RT_SERIAL_MAGIC);
    memcpy(bytes + sizeof RT_SERIAL_MAGIC, d, sizeof *d);
    return RT_OK;
}

int rt_deserialize(rt_data *d, const unsigned char *bytes, size_t size)
{
    if (size != rt_serialized_size() || memcmp(bytes, RT_SERIAL_MAGIC, sizeof RT_SERIAL_MAGIC))
        return RT_ERROR;
    memcpy(d, bytes + sizeof RT_SERIAL_MAGIC, sizeof *d);
    return RT_OK;
}
