/* RailTrack native FMU: the track model (see railtrack_model.h): the pads' grids (blend,
 * static curve, per-wheel static deflections), initialisation, activation and the
 * parameter checks (the exact step: railtrack_step.c; model exchange, the variables and
 * the FMU state: railtrack_vars.c). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>   /* vsnprintf into the instance's buffer on refusals only: no I/O */
#include <string.h>

#define RT_FITS_DATA   /* the fit tables are defined here, once (railtrack_fits.h) */
#include "railtrack_internal.h"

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
int rt_blend(const rt_pad *pad, double F, double *lam)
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
double rt_static_curve(const rt_pad *pad, double F, int p, double *slope)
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
    int j = rt_blend(pad, F, &lam);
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
void rt_static_matrix(const rt_pad *pad, double F, double S[RT_NP][RT_NP])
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
void rt_wheel_deflections(const rt_pad *pad, const double L[RT_NP], double w0[RT_NP])
{
#if RT_NP > 1
    double Fm = 0.0, Sm[RT_NP][RT_NP], Sp[RT_NP][RT_NP];
    int equal = 1;
    for (int p = 0; p < RT_NP; p++) {
        Fm += L[p];
        equal = equal && L[p] == L[0];
    }
    if (!equal) {
        rt_static_matrix(pad, Fm / RT_NP, Sm);
        for (int p = 0; p < RT_NP; p++) {
            double w = rt_static_curve(pad, L[p], p, NULL);
            rt_static_matrix(pad, L[p], Sp);
            for (int q = 0; q < RT_NP; q++)
                if (q != p)
                    w += 0.5 * (Sp[p][q] + Sm[p][q]) * (L[q] - L[p]);
            w0[p] = w;
        }
        return;
    }
#endif
    for (int p = 0; p < RT_NP; p++)
        w0[p] = rt_static_curve(pad, L[0], p, NULL);
}

/* the pad and load the calculated parameters describe: the selected ones, else the pad set
 * (or the default) at static_load clamped to its range */
const rt_pad *rt_shown_pad(const rt_instance *m, double *F)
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
double rt_shown_deflection(const rt_instance *m, const rt_pad *pad, double F, int p)
{
    double L[RT_NP], w[RT_NP];
    if (m->pad)
        return m->w0[p];
    wheel_loads(m, L);
    for (int q = 0; q < RT_NP; q++)
        if (!(L[q] >= pad->load_min && L[q] <= pad->load_max) || pad->count < 2)
            return rt_static_curve(pad, F, p, NULL);
    rt_wheel_deflections(pad, L, w);
    return w[p];
}

int rt_blend_order(const rt_pad *pad, double F)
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
        m->d.disp[p] = rt_static_curve(pad, pad->nominal, p, NULL);
    }
    m->d.phase = RT_INSTANTIATED;
    m->pad = NULL;
    m->key[0] = -1.0;
    for (int i = 0; i < RT_CACHE; i++)
        m->cache[i].h = -1.0;
}

/* derived data of d.pad_index, d.static_load, d.filter_hz: the active fits, their blocks,
 * C A and C B, the static deflection; the coefficient cache is cleared */
void rt_activate(rt_instance *m)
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
    m->order = rt_blend_order(pad, F);
    rt_wheel_deflections(pad, L, m->w0);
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
            rt_wheel_deflections(pad, L, w);
            for (int p = 0; p < RT_NP; p++) {
                const double e = rt_static_curve(pad, pad->load_max, p, NULL);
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
        rt_activate(m);
        memset(m->d.x, 0, sizeof m->d.x);
        for (int p = 0; p < RT_NP; p++) {   /* each filter at rest at its wheel's load */
            m->d.xf[2 * p] = m->F[p];
            m->d.xf[2 * p + 1] = 0.0;
        }
        m->d.warned = 0;
    }
    if (m->scheduled)
        rt_sched_outputs(m);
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
