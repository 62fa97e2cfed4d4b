/* RailTrack bay FMUs: the bay-scheduled track model (see railtrack_bay_model.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>   /* vsnprintf into the instance's buffer on refusals only: no I/O */
#include <string.h>

#define RT_FITS_DATA
#include "railtrack_bay_model.h"
#include "railtrack_phi.h"

static const char RT_SERIAL_MAGIC[8] = {'R', 'T', 'B', 'A', 'Y', 'S', '0', '1'};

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

static int find_pad(const char *name)
{
    for (int i = 0; i < RT_N_PADS; i++)
        if (strcmp(RT_BAY_FITS[i].pad, name) == 0)
            return i;
    return -1;
}

/* the selected fit, else the one of the pad set so far (or the default) */
static const rt_bay_fit *shown_fit(const rt_instance *m)
{
    int i;
    if (m->fit)
        return m->fit;
    i = find_pad(m->d.pad);
    return &RT_BAY_FITS[i < 0 ? RT_DEFAULT_PAD : i];
}

/* ---- the blend over the bay ------------------------------------------------------------ */

/* xi = (x mod d)/d in [0, 1) (Python's float %: the sign of the divisor) */
static double bay_xi(const rt_bay_fit *f, double x)
{
    double xi = fmod(x / f->bay, 1.0);
    if (xi != 0.0 && xi < 0.0)
        xi += 1.0;
    return xi;
}

/* knot interval j and weight lam of the blend at xi (BayFits.weights), and dlam/dxi */
static int bay_weights(const rt_bay_fit *f, double xi, double *lam, double *dlam)
{
    const double pi = acos(-1.0);
    const double s = sin(pi * xi), u = s * s;
    int lo = 0, hi = f->n_knots, j;
    double l, du;
    while (lo < hi) {                 /* bisect_right: first knot > u */
        int mid = (lo + hi) / 2;
        if (u < f->knots_u[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    j = lo - 1;
    if (j > f->n_knots - 2)
        j = f->n_knots - 2;
    if (j < 0)
        j = 0;
    du = f->knots_u[j + 1] - f->knots_u[j];
    l = (u - f->knots_u[j]) / du;
    *lam = l < 0.0 ? 0.0 : (l > 1.0 ? 1.0 : l);
    if (dlam)
        *dlam = pi * sin(2.0 * pi * xi) / du;
    return j;
}

/* the moving static load's Fourier coefficients at speed v >= 0 (docs/model.md 12.4):
 * Catmull-Rom in v over the table (through v = 0 with c(-v) = conj c(v), held beyond the
 * last speed); kept for the next call, since a run mostly keeps its speed */
static const double (*moving_coefficients(rt_instance *m, double v))[2]
{
    const rt_bay_fit *f = m->fit;
    const int n = f->ms_n;
    double s, t;
    int j;
    if (v == m->ms_v)
        return m->ms_c;
    s = v / f->ms_dv;
    j = s < (double)(n - 2) ? (int)s : n - 2;
    t = s - j < 1.0 ? s - j : 1.0;
    for (int k = 0; k < RT_MS_HARM; k++)
        for (int p = 0; p < 2; p++) {
            const double p1 = f->ms_c[j][k][p], p2 = f->ms_c[j + 1][k][p];
            /* c(-V) = conj c(V): the real part even, the imaginary part odd */
            const double p0 = j > 0 ? f->ms_c[j - 1][k][p]
                                    : (p == 0 ? 1.0 : -1.0) * f->ms_c[1][k][p];
            const double p3 = j + 2 < n ? f->ms_c[j + 2][k][p] : 2.0 * p2 - p1;
            m->ms_c[k][p] = 0.5 * (2.0 * p1 + t * ((p2 - p0) + t * ((2.0 * p0 - 5.0 * p1 + 4.0
                * p2 - p3) + t * (3.0 * (p1 - p2) + p3 - p0))));
        }
    m->ms_v = v;
    return m->ms_c;
}

/* delta(xi; v) (m) and d delta/d xi: the Fourier series over the bay; moving backwards
 * mirrors the bay, xi -> 1 - xi */
static double moving_static(rt_instance *m, double xi, double v, double *dxi)
{
    const double pi = acos(-1.0);
    const double (*c)[2];
    double sign = 1.0, w = 0.0, dw = 0.0, c1, s1, ck = 1.0, sk = 0.0;
    if (v < 0.0) {
        v = -v;
        xi = xi > 0.0 ? 1.0 - xi : 0.0;
        sign = -1.0;
    }
    c = moving_coefficients(m, v);
    c1 = cos(2.0 * pi * xi);
    s1 = sin(2.0 * pi * xi);
    for (int k = 0; k < RT_MS_HARM; k++) {
        w += c[k][0] * ck - c[k][1] * sk;
        dw -= 2.0 * pi * k * (c[k][0] * sk + c[k][1] * ck);
        {   /* e^{2 pi i (k+1) xi} by rotation */
            const double ck1 = ck * c1 - sk * s1;
            sk = sk * c1 + ck * s1;
            ck = ck1;
        }
    }
    *dxi = sign * dw;
    return w;
}

/* outputs at wheel position x moving at speed v, force deviation dF (N) */
static void bay_outputs(rt_instance *m, double x, double v, double dF)
{
    const rt_bay_fit *f = m->fit;
    const double *q = m->d.x;
    double lam, dlam, y0 = 0.0, y1 = 0.0, r0 = 0.0, r1 = 0.0;
    const double xi = bay_xi(f, x);
    const int j = bay_weights(f, xi, &lam, &dlam), n = f->order;
    const double *C0 = f->C[j], *C1 = f->C[j + 1], *A0 = m->CA[j], *A1 = m->CA[j + 1];
    for (int i = 0; i < n; i++) {
        y0 += C0[i] * q[i];
        y1 += C1[i] * q[i];
        r0 += A0[i] * q[i];
        r1 += A1[i] * q[i];
    }
    {
        const double w0 = (1.0 - lam) * f->w0[j] + lam * f->w0[j + 1];
        const double rate = (1.0 - lam) * (r0 + m->CB[j] * dF) + lam * (r1 + m->CB[j + 1] * dF);
        /* convection: (V/d) (dw0/dxi + dC/dxi q), dC/dxi = dlam (C_j+1 - C_j) */
        const double conv = dlam * ((f->w0[j + 1] - f->w0[j]) + (y1 - y0));
        double dms;
        const double ms = moving_static(m, xi, v, &dms);
        m->d.disp = w0 + ms + ((1.0 - lam) * y0 + lam * y1);
        m->d.vel = rate + v / f->bay * (conv + dms);
    }
}

int rt_port_vr(unsigned vr, int *port)
{
    *port = vr == RT_VR_POSITION ? 1 : 0;
    return vr == RT_VR_FORCE || vr == RT_VR_POSITION ? RT_P_FORCE : -1;
}

void rt_init(rt_instance *m, rt_log_fn log, void *log_ctx, int me)
{
    const rt_bay_fit *f = &RT_BAY_FITS[RT_DEFAULT_PAD];
    memset(m, 0, sizeof *m);
    m->log = log;
    m->log_ctx = log_ctx;
    m->me = me;
    strcpy(m->d.pad, f->pad);
    m->d.pad_index = -1;
    m->d.static_load = f->static_load;
    m->d.u[0][0] = f->static_load;
    m->d.disp = f->w0[0];
    m->d.phase = RT_INSTANTIATED;
    m->fit = NULL;
    for (int i = 0; i < RT_CACHE; i++)
        m->cache[i].h = -1.0;
}

/* C_j A and C_j B of every knot of the selected fit */
static void activate(rt_instance *m, int pad_index)
{
    const rt_bay_fit *f = &RT_BAY_FITS[pad_index];
    m->fit = f;
    m->ms_v = NAN;   /* the moving static load's coefficients are the new fit's */
    for (int j = 0; j < f->n_knots; j++) {
        const double *C = f->C[j];
        m->CB[j] = 0.0;
        for (int k = 0; k < f->n_blocks; k++) {
            const rt_bay_block *b = &f->blocks[k];
            const int i = b->index;
            if (b->two) {
                /* x1' = a x1 + b x2, x2' = -b x1 + a x2 */
                m->CA[j][i] = C[i] * b->a - C[i + 1] * b->b;
                m->CA[j][i + 1] = C[i] * b->b + C[i + 1] * b->a;
                m->CB[j] += C[i] * b->B1 + C[i + 1] * b->B2;
            } else {
                m->CA[j][i] = C[i] * b->a;
                m->CB[j] += C[i] * b->B1;
            }
        }
    }
    for (int i = 0; i < RT_CACHE; i++)
        m->cache[i].h = -1.0;
}

int rt_select(rt_instance *m)
{
    int pi;
    const rt_bay_fit *f;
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
    f = &RT_BAY_FITS[pi];
    if (!(fabs(m->d.static_load - f->static_load) <= 1e-9 * f->static_load)) {
        rt_log(m, RT_ERROR, "logStatusError",
               "static_load = %.17g N is outside the loads this FMU serves with pad '%s' "
               "(%.17g N only: the bay fits are made at one load)", m->d.static_load, f->pad,
               f->static_load);
        return RT_ERROR;
    }
    if (m->d.filter_hz != 0.0) {
        rt_log(m, RT_ERROR, "logStatusError",
               "load_filter_frequency = %g Hz: the discrete-support FMU supports only 0 (the "
               "fixed-load model)", m->d.filter_hz);
        return RT_ERROR;
    }
    for (int k = 0; k < 4; k++)
        for (int p = 0; p < 2; p++)
            if (!isfinite(m->d.u[k][p])) {
                static const char *const names[2][4] = {
                    {"contact_force", "contact_force_rate", "contact_force_rate2",
                     "contact_force_rate3"},
                    {"wheel_position", "wheel_speed", "wheel_position (2nd derivative)",
                     "wheel_position (3rd derivative)"}};
                rt_log(m, RT_ERROR, "logStatusError", "%s must be finite, got %g",
                       names[p][k], m->d.u[k][p]);
                return RT_ERROR;
            }
    m->d.static_load = f->static_load;
    if (!m->d.force_set)
        m->d.u[0][0] = f->static_load;   /* never set: at rest in equilibrium */
    if (m->d.pad_index != pi || !m->fit) {
        activate(m, pi);
        memset(m->d.x, 0, sizeof m->d.x);
    }
    m->d.pad_index = pi;
    m->d.position0 = m->d.u[0][1];
    rt_me_outputs(m);
    return RT_OK;
}

/* ---- exact step coefficients (the one-wheel model's, railtrack_step.c) ----------------- */

static const rt_coeffs *coeffs(rt_instance *m, double h)
{
    rt_coeffs *c;
    const rt_bay_fit *f = m->fit;
    for (int i = 0; i < RT_CACHE; i++)
        if (m->cache[i].h == h)
            return &m->cache[i];
    c = &m->cache[m->cache_next];
    m->cache_next = (m->cache_next + 1) % RT_CACHE;
    for (int k = 0; k < f->n_blocks; k++) {
        const rt_bay_block *b = &f->blocks[k];
        cplx z = {b->a * h, -b->b * h};        /* mu = a - i b */
        cplx ez, phi[4], beta = {b->B1, b->two ? b->B2 : 0.0};
        phis(z, &ez, phi);
        c->E[k][0] = ez.re;
        c->E[k][1] = ez.im;
        block_gains(beta, phi, h, h, c->G[k]);
    }
    c->h = h;
    return c;
}

/* ---- co-simulation -------------------------------------------------------------------- */

static int check_step(rt_instance *m, double t, double h)
{
    double tol;
    if (m->d.phase != RT_RUNNING || !m->fit) {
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
    if (!isfinite(t) || t < m->d.time - tol || t > m->d.time + tol) {
        rt_log(m, RT_DISCARD, "logStatusDiscard",
               "doStep refused: step from t = %.17g s does not start where the previous one "
               "ended (%.17g s)", t, m->d.time);
        return RT_DISCARD;
    }
    for (int k = 0; k < 4; k++)
        for (int p = 0; p < 2; p++)
            if (!isfinite(m->d.u[k][p])) {
                rt_log(m, RT_DISCARD, "logStatusDiscard",
                       "doStep refused: %s input (derivative order %d) must be finite, got %g",
                       p ? "wheel_position" : "contact_force", k, m->d.u[k][p]);
                return RT_DISCARD;
            }
    return RT_OK;
}

int rt_do_step(rt_instance *m, double t, double h)
{
    const rt_coeffs *c;
    const rt_bay_fit *f;
    double u[4], x1, v1;
    int s = check_step(m, t, h);
    if (s != RT_OK)
        return s;
    f = m->fit;
    c = coeffs(m, h);
    u[0] = m->d.u[0][0] - m->d.static_load;
    u[1] = m->d.u[1][0];
    u[2] = m->d.u[2][0];
    u[3] = m->d.u[3][0];
    for (int k = 0; k < f->n_blocks; k++) {
        const rt_bay_block *b = &f->blocks[k];
        const int i = b->index;
        const double g1 = c->G[k][0][0] * u[0] + c->G[k][1][0] * u[1] + c->G[k][2][0] * u[2]
            + c->G[k][3][0] * u[3];
        const double g2 = c->G[k][0][1] * u[0] + c->G[k][1][1] * u[1] + c->G[k][2][1] * u[2]
            + c->G[k][3][1] * u[3];
        if (b->two) {
            const double a1 = m->d.x[i], a2 = m->d.x[i + 1];
            m->d.x[i] = c->E[k][0] * a1 - c->E[k][1] * a2 + g1;
            m->d.x[i + 1] = c->E[k][0] * a2 + c->E[k][1] * a1 + g2;
        } else {
            m->d.x[i] = c->E[k][0] * m->d.x[i] + g1;
        }
    }
    /* the end of the step: the force cubic's and the position cubic's end values */
    x1 = m->d.u[0][1] + h * (m->d.u[1][1] + h * (0.5 * m->d.u[2][1] + h * m->d.u[3][1] / 6.0));
    v1 = m->d.u[1][1] + h * (m->d.u[2][1] + 0.5 * h * m->d.u[3][1]);
    bay_outputs(m, x1, v1, u[0] + h * (u[1] + h * (0.5 * u[2] + h * u[3] / 6.0)));
    m->d.time = t + h;
    return RT_OK;
}

/* ---- model exchange ------------------------------------------------------------------- */

void rt_me_outputs(rt_instance *m)
{
    if (!m->fit) {
        const rt_bay_fit *f = shown_fit(m);
        double lam;
        const int j = bay_weights(f, bay_xi(f, m->d.u[0][1]), &lam, NULL);
        m->d.disp = (1.0 - lam) * f->w0[j] + lam * f->w0[j + 1];
        m->d.vel = 0.0;
        return;
    }
    bay_outputs(m, m->d.u[0][1], m->d.u[1][1], m->d.u[0][0] - m->d.static_load);
}

void rt_get_states(rt_instance *m, double *x)
{
    for (int i = 0; i < RT_NX; i++)
        x[i] = m->d.x[i];
}

void rt_set_states(rt_instance *m, const double *x)
{
    for (int i = 0; i < RT_NX; i++)
        m->d.x[i] = x[i];
}

void rt_state_nominals(const rt_instance *m, double *x)
{
    (void)m;
    for (int i = 0; i < RT_NX; i++)
        x[i] = 1.0;
}

void rt_derivatives(const rt_instance *m, double *dx)
{
    const rt_bay_fit *f = m->fit;
    double dF;
    for (int i = 0; i < RT_NX; i++)
        dx[i] = 0.0;
    if (!f)
        return;
    dF = m->d.u[0][0] - m->d.static_load;
    for (int k = 0; k < f->n_blocks; k++) {
        const rt_bay_block *b = &f->blocks[k];
        const int i = b->index;
        if (b->two) {
            dx[i] = b->a * m->d.x[i] + b->b * m->d.x[i + 1] + b->B1 * dF;
            dx[i + 1] = -b->b * m->d.x[i] + b->a * m->d.x[i + 1] + b->B2 * dF;
        } else {
            dx[i] = b->a * m->d.x[i] + b->B1 * dF;
        }
    }
}

/* ---- variables ------------------------------------------------------------------------ */

static int fixed_parameter(rt_instance *m, const char *name)
{
    if (m->d.phase >= RT_RUNNING) {
        rt_log(m, RT_ERROR, "logStatusError",
               "%s is a fixed parameter: it cannot be set after initialisation", name);
        return RT_ERROR;
    }
    return RT_OK;
}

int rt_set_real(rt_instance *m, unsigned vr, double value)
{
    switch (vr) {
    case RT_VR_FORCE: m->d.u[0][0] = value; m->d.force_set = 1; return RT_OK;
    case RT_VR_RATE1: case RT_VR_RATE2: case RT_VR_RATE3:
        m->d.u[vr - RT_VR_RATE1 + 1][0] = value;
        return RT_OK;
    case RT_VR_POSITION: m->d.u[0][1] = value; return RT_OK;
    case RT_VR_SPEED: m->d.u[1][1] = value; return RT_OK;
    case RT_VR_STATIC_LOAD:
        if (fixed_parameter(m, "static_load") != RT_OK)
            return RT_ERROR;
        m->d.static_load = value;
        return RT_OK;
    case RT_VR_FILTER:
        if (fixed_parameter(m, "load_filter_frequency") != RT_OK)
            return RT_ERROR;
        m->d.filter_hz = value;
        return RT_OK;
    default: break;
    }
    if (vr >= RT_VR_STATE0 && vr < RT_VR_END) {
        rt_log(m, RT_ERROR, "logStatusError",
               "value reference %u is a state or derivative: set states with "
               "SetContinuousStates", vr);
        return RT_ERROR;
    }
    rt_log(m, RT_ERROR, "logStatusError",
           "value reference %u is not a settable Real (inputs: 0, 10, 11, 12, 15, 16; "
           "parameters: 4, 13)", vr);
    return RT_ERROR;
}

int rt_get_real(rt_instance *m, unsigned vr, double *value)
{
    const rt_bay_fit *f = shown_fit(m);
    double lam;
    int j;
    switch (vr) {
    case RT_VR_FORCE: *value = m->d.u[0][0]; return RT_OK;
    case RT_VR_RATE1: case RT_VR_RATE2: case RT_VR_RATE3:
        *value = m->d.u[vr - RT_VR_RATE1 + 1][0];
        return RT_OK;
    case RT_VR_POSITION: *value = m->d.u[0][1]; return RT_OK;
    case RT_VR_SPEED: *value = m->d.u[1][1]; return RT_OK;
    case RT_VR_DISPLACEMENT:
        if (!m->fit)
            rt_me_outputs(m);   /* before exit-initialisation: at rest where the wheel is */
        *value = m->d.disp;
        return RT_OK;
    case RT_VR_VELOCITY: *value = m->d.vel; return RT_OK;
    case RT_VR_STATIC_LOAD: *value = m->d.static_load; return RT_OK;
    case RT_VR_FILTER: *value = m->d.filter_hz; return RT_OK;
    case RT_VR_STATIC_DEFLECTION:
        /* at the wheel position of initialisation (before it: the one set so far) */
        j = bay_weights(f, bay_xi(f, m->fit ? m->d.position0 : m->d.u[0][1]), &lam, NULL);
        *value = (1.0 - lam) * f->w0[j] + lam * f->w0[j + 1];
        return RT_OK;
    case RT_VR_BAND_LOW: *value = f->band_low; return RT_OK;
    case RT_VR_BAND_HIGH: *value = f->band_high; return RT_OK;
    case RT_VR_BAY: *value = f->bay; return RT_OK;
    case RT_VR_TIME: *value = m->d.time; return RT_OK;
    default: break;
    }
    if (vr >= RT_VR_STATE0 && vr < RT_VR_DER0) {
        *value = m->d.x[vr - RT_VR_STATE0];
        return RT_OK;
    }
    if (vr >= RT_VR_DER0 && vr < RT_VR_END) {
        double dx[RT_NX];
        rt_derivatives(m, dx);
        *value = dx[vr - RT_VR_DER0];
        return RT_OK;
    }
    rt_log(m, RT_ERROR, "logStatusError", "unknown Real value reference %u", vr);
    return RT_ERROR;
}

int rt_set_string(rt_instance *m, unsigned vr, const char *value)
{
    if (vr != RT_VR_PAD) {
        rt_log(m, RT_ERROR, "logStatusError",
               "value reference %u is not a settable String (pad: 3)", vr);
        return RT_ERROR;
    }
    if (fixed_parameter(m, "pad") != RT_OK)
        return RT_ERROR;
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
    switch (vr) {
    case RT_VR_PAD: *value = m->d.pad; return RT_OK;
    case RT_VR_DAMPING: *value = shown_fit(m)->damping; return RT_OK;
    case RT_VR_SUPPORT: *value = "discrete"; return RT_OK;
    case RT_VR_BEAM: *value = RT_BEAM; return RT_OK;
    default: break;
    }
    rt_log(m, RT_ERROR, "logStatusError", "unknown String value reference %u", vr);
    return RT_ERROR;
}

int rt_get_integer(rt_instance *m, unsigned vr, int *value)
{
    if (vr == RT_VR_ORDER) {
        *value = shown_fit(m)->order;
        return RT_OK;
    }
    rt_log(m, RT_ERROR, "logStatusError", "unknown Integer value reference %u", vr);
    return RT_ERROR;
}

/* ---- FMU state ------------------------------------------------------------------------ */

int rt_set_state_data(rt_instance *m, const rt_data *d)
{
    if (d->pad_index >= RT_N_PADS || d->pad_index < -1) {
        rt_log(m, RT_ERROR, "logStatusError", "FMU state is corrupt (pad index %d)",
               d->pad_index);
        return RT_ERROR;
    }
    m->d = *d;
    m->d.pad[RT_PAD_LEN - 1] = '\0';
    if (d->pad_index >= 0) {
        if (m->fit != &RT_BAY_FITS[d->pad_index])
            activate(m, d->pad_index);
    } else {
        m->fit = NULL;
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
