/* RailTrack native FMU: model exchange (outputs, states, derivatives), the variables and
 * the FMU state (see railtrack_model.h). */
#include <math.h>
#include <string.h>

#include "railtrack_internal.h"

static const char RT_SERIAL_MAGIC[8] = {'R', 'T', 'R', 'K', 'S', 'T', '0', '2'};

/* ---- model exchange ------------------------------------------------------------------- */

void rt_me_outputs(rt_instance *m)
{
    if (!m->pad) {
        double F;
        const rt_pad *pad = rt_shown_pad(m, &F);
        for (int p = 0; p < RT_NP; p++) {
            m->d.disp[p] = rt_shown_deflection(m, pad, F, p);
            m->d.vel[p] = 0.0;
        }
        return;
    }
    if (m->scheduled) {
        rt_sched_outputs(m);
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
    const rt_pad *pad = rt_shown_pad(m, &F);
    const rt_fit *f = &RT_FITS[pad->first];
    int port, kind = rt_port_vr(vr, &port);
    switch (kind) {
    case RT_P_FORCE: case RT_P_RATE1: case RT_P_RATE2: case RT_P_RATE3:
        *value = m->d.u[kind][port];
        return RT_OK;
    case RT_P_DISP:
        /* before exit-initialisation: at rest under the static_load set so far */
        *value = m->pad ? m->d.disp[port] : rt_shown_deflection(m, pad, F, port);
        return RT_OK;
    case RT_P_VEL: *value = m->d.vel[port]; return RT_OK;
    case RT_P_POSITION: *value = f->position[port]; return RT_OK;
    case RT_P_DEFLECTION: *value = rt_shown_deflection(m, pad, F, port); return RT_OK;
    default: break;
    }
    if ((RT_NP == 1 && vr == RT_VR_FILTER) || (RT_NP > 1 && vr == RT_VR_PORT_FILTER)) {
        *value = m->d.filter_hz;
        return RT_OK;
    }
    switch (vr) {
    case RT_VR_STATIC_LOAD: *value = m->d.static_load; return RT_OK;
    case RT_VR_STATIC_DEFLECTION: *value = rt_shown_deflection(m, pad, F, 0); return RT_OK;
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
    const rt_fit *f = &RT_FITS[rt_shown_pad(m, &F)->first];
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
    const rt_pad *pad = rt_shown_pad(m, &F);
    if (vr == RT_VR_ORDER) {
        *value = m->pad ? m->order : rt_blend_order(pad, F);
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
            rt_activate(m);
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
