/* RailTrack native FMU: the track model shared by the FMI 2.0 and FMI 3.0 interfaces.
 *
 * The dynamic rail displacement under one wheel is the state-space fit of the causal rail
 * receptance, x' = A x + B dF, w - w0 = C x (D = 0), with A in real modal form: 1x1 blocks
 * (real poles) and 2x2 blocks [[a, b], [-b, a]] (complex pairs a -/+ i b). A 2x2 block is one
 * complex scalar z = x1 + i x2 with z' = (a - i b) z + (B1 + i B2) dF, so every block is
 * stepped exactly in closed form: for the force over a step given as a Taylor cubic
 * dF(t0 + s) = u0 + u1 s + u2 s^2/2 + u3 s^3/6,
 *     z(h) = e^{mu h} z(0) + beta sum_k u_k h^{k+1} phi_{k+1}(mu h),
 * phi_j the exponential-integral functions (series for |mu h| < 1, expm1 and the forward
 * recurrence otherwise). The fit numbers come from railtrack_fits.h, generated at build time
 * from models/load_fits (one wheel) or models/fits (never edited by hand).
 *
 * Any static load F of a pad's range (one wheel): the fits at its two neighbouring grid loads
 * F_j <= F <= F_j+1 in parallel, outputs weighted (1 - lam) and lam (lam linear in
 * sqrt(F - o_j), railtrack.loadfits.blend_weights); at a grid load one fit alone. The static
 * deflection w0(F) is the cubic Hermite curve through the grid's w0 with slopes dw0/dF.
 * Several wheels at per-wheel loads F_p (static_load[j], within +-25 % of their mean Fm): the
 * dynamics of the common load Fm, port p linearised about F_p, and
 *     w0_p = w0_p(F_p) + sum_q (S_pq(F_p) + S_pq(Fm)) / 2 (F_q - F_p)
 * with S the blend's static matrix at a common load (fmu_src/railtrack_fmu.py, _LoadGrid).
 *
 * Load-scheduled co-simulation (load_filter_frequency f_c > 0, railtrack.scheduled):
 * Fm, the contact force F through the critically damped filter Fm'' = wc^2 (F - Fm) - 2 wc Fm',
 * wc = 2 pi f_c; every grid fit i of the pad driven by F - Fm; w = w0(Fm) + sum_i lam_i(Fm) y_i.
 * Several wheels (fmu_src/railtrack_fmu.py, _Scheduled): one filter per port, every grid fit
 * driven by each port's F_p - Fm_p, the weights at the mean of the Fm_p, w0_p the per-wheel
 * static rule below at the Fm_p; each port's F_p - Fm_p steps as one wheel's does.
 * With F held over a step, F - Fm = -(d0 + q s) e^{-wc s} (d0 = Fm(0) - F, q = Fm'(0) + wc d0),
 * so a block steps in closed form again:
 *     z(h) = e^{mu h} z(0) - beta e^{-wc h} (d0 h phi_1(nu h) + q h^2 phi_2(nu h)),  nu = mu + wc.
 * Under a force cubic (the rate inputs) e = F - Fm is an entire function: with wc h < 0.25 its
 * Taylor series e = sum_m e_m s^m/m! (e_m = F^(m)(0) - Fm^(m)(0), Fm's by the filter's
 * recurrence Fm_{m+2} = wc^2 (F_m - Fm_m) - 2 wc Fm_{m+1}) gives
 *     z(h) = e^{mu h} z(0) + beta sum_m e_m h^{m+1} phi_{m+1}(mu h)   (18 terms);
 * above it the quadratic particular solution of (D + wc)^2 e = F'' + 2 wc F' plus the
 * transient (d0' + q' s) e^{-wc s} in closed form (which cancel badly for small wc h).
 *
 * Built with the load filter in model exchange (RT_NXF = 2, one wheel; else, and with several
 * wheels, refused), model
 * exchange runs the same load-scheduled model as a continuous-time parameter-varying state
 * equation: states every grid fit's modal states, then Fm and Fm', x_i' = A_i x_i + B_i (F - Fm), the filter's equation above, the outputs those of
 * the co-simulation (rt_sched_outputs). The fixed-load model uses the blend's states only (the
 * rest stay 0).
 *
 * C99, no global mutable state, no allocation and no I/O in the stepping path: messages
 * reach the host only through the logger callback of the interface.
 */
#ifndef RAILTRACK_MODEL_H
#define RAILTRACK_MODEL_H

#include <stddef.h>

#include "railtrack_fits.h"

/* value references, the same in every RailTrack FMU (../shared/CONTRACT.md) */
enum {
    RT_VR_FORCE = 0,
    RT_VR_DISPLACEMENT = 1,
    RT_VR_VELOCITY = 2,
    RT_VR_PAD = 3,
    RT_VR_STATIC_LOAD = 4,
    RT_VR_STATIC_DEFLECTION = 5,
    RT_VR_BAND_LOW = 6,
    RT_VR_BAND_HIGH = 7,
    RT_VR_ORDER = 8,
    RT_VR_DAMPING = 9,
    RT_VR_RATE1 = 10,
    RT_VR_RATE2 = 11,
    RT_VR_RATE3 = 12,
    /* several wheels (RT_NP >= 2; none for one wheel): wheel_position[j], j = 1..N, then
     * static_deflection[j], then per port j = 2..N its six flow variables contact_force[j],
     * rail_displacement[j], rail_velocity[j], contact_force_rate[j], _rate2[j], _rate3[j];
     * port 1's flow variables keep value references 0, 1, 2, 10, 11, 12 */
    RT_VR_PORTS = 13,
    RT_VR_FILTER = 13,  /* one wheel only: load_filter_frequency */
    RT_VR_TIME = RT_VR_PORTS + RT_PORT_VRS + (RT_NP == 1 ? 1 : 0),  /* FMI 3.0 independent
                                                                     * variable; unused in 2.0 */
    /* model exchange: states 1..RT_NX0, their derivatives, then states RT_NX0+1..RT_NX and
     * theirs (RT_NX0: the states of the build without load grids; value references kept) */
    RT_VR_STATE0 = RT_VR_TIME + 1,
    RT_VR_DER0 = RT_VR_STATE0 + RT_NX0,
    RT_VR_STATE1 = RT_VR_DER0 + RT_NX0,
    RT_VR_DER1 = RT_VR_STATE1 + (RT_NX - RT_NX0),
    RT_VR_END = RT_VR_STATE0 + 2 * RT_NX,
    /* several wheels: static_load[j], j = 1..N (after the states: earlier references kept) */
    RT_VR_WHEEL_LOAD = RT_VR_END,
    RT_VR_LAST = RT_VR_END + (RT_NP > 1 ? RT_NP : 0),
    RT_VR_PORT_FILTER = RT_VR_LAST  /* several wheels: load_filter_frequency */
};

/* what a port variable is: 0..3 the force and its rates (index into rt_data.u) */
enum { RT_P_FORCE = 0, RT_P_RATE1 = 1, RT_P_RATE2 = 2, RT_P_RATE3 = 3, RT_P_DISP = 4,
       RT_P_VEL = 5, RT_P_POSITION = 6, RT_P_DEFLECTION = 7 };

enum { RT_OK = 0, RT_WARNING = 1, RT_DISCARD = 2, RT_ERROR = 3 };

/* phases of an instance */
enum { RT_INSTANTIATED = 0, RT_INIT_MODE = 1, RT_RUNNING = 2, RT_TERMINATED = 3 };

#define RT_CACHE 4      /* step sizes whose coefficients are kept */
#define RT_SER 18       /* scheduled cubic steps: Taylor terms of F - Fm (wc h < RT_SER_WCH) */
#define RT_SER_WCH 0.25 /* (2 wc h)^18 / 18! < 1e-20; above it the closed form, whose
                         * quadratic and transient then cancel by (wc h)^-3 < 64 at most */
#define RT_PAD_LEN 32
#define RT_MSG_LEN 400
#define RT_MODELS (RT_MAX_GRID > 2 ? RT_MAX_GRID : 2)   /* active fits at most */

typedef void (*rt_log_fn)(void *ctx, int status, const char *category, const char *message);

typedef struct {
    double h;
    double E[RT_NB_ALL][2];            /* e^{mu h} */
    /* fixed load: beta_p h^{k+1} phi_{k+1}(mu h), k = 0..3, port p; scheduled: k = 0, 1 the
     * terms beta e^{-wc h} h^{k+1} phi_{k+1}(nu h) of the filter's deviation */
    double G[RT_NB_ALL][RT_NP][4][2];
    double ef;                         /* scheduled: e^{-wc h} */
    /* scheduled: h^{m+1} phi_{m+1}(mu h), m = 0..RT_SER-1 (times a port's beta: the response
     * to the Taylor terms of its F - Fm under a force cubic; without beta, so that several
     * ports share it) */
    double S[RT_NB_ALL][RT_SER][2];
} rt_coeffs;

/* everything an FMU state holds (plain data: copied and serialised as it is) */
typedef struct {
    char pad[RT_PAD_LEN];
    int pad_too_long;
    int phase;
    int pad_index;                     /* -1: none selected yet */
    int force_set[RT_NP];              /* contact_force set by the host (else: static_load) */
    int warned;                        /* scheduled: the out-of-range warning was logged */
    double static_load;
    double filter_hz;                  /* load_filter_frequency, Hz (0: fixed load) */
    double loads[RT_NP];               /* several wheels: static_load[j], N (0: static_load) */
    double u[4][RT_NP];                /* contact force (total, N) and its rates 1..3, per port */
    double x[RT_NX_ALL];               /* fixed load: lower neighbour's states, then upper's;
                                        * scheduled: every grid fit's, increasing load */
    double xf[2 * RT_NP];              /* scheduled: filtered load Fm (N) and Fm' (N/s), per
                                        * port (Fm_1, Fm_1', Fm_2, ...) */
    double time;
    double disp[RT_NP], vel[RT_NP];    /* outputs at `time`, per port */
} rt_data;

/* one modal block of an active fit */
typedef struct {
    const rt_block *b;
    int model;                         /* active fit it belongs to */
    int i;                             /* its first state in rt_data.x */
    double CA[RT_NP][2];               /* C A of its states: rail velocity, per port */
    double CAt[2][RT_NP];              /* the same, by state: contiguous over the ports */
} rt_blk;

typedef struct {
    rt_data d;
    const rt_pad *pad;                 /* the selected pad (NULL: none) */
    int scheduled;
    double wc;                         /* scheduled: the filter's corner, rad/s */
    int n_models, first;               /* active fits RT_FITS[first .. first + n_models - 1] */
    double weight[RT_MODELS];          /* fixed load: the blend's weights */
    double w0[RT_NP];                  /* static deflection at static_load */
    double F[RT_NP];                   /* each port's static load, N: the inputs' origin */
    double key_loads[RT_NP];           /* the per-wheel loads the derived data are for */
    int order;                         /* order of the blend at static_load (fit_order) */
    int n_blk;
    rt_blk blk[RT_NB_ALL];
    double CB[RT_MODELS][RT_NP][RT_NP]; /* C B per active fit: direct feed-through */
    double key[3];                     /* pad, load, filter the derived data are for */
    rt_coeffs cache[RT_CACHE];
    int cache_next;
    int me;                            /* instantiated for model exchange */
    rt_log_fn log;
    void *log_ctx;
    char msg[RT_MSG_LEN];
} rt_instance;

/* the port variable behind a value reference: RT_P_* (and *port, 0-based), or -1 */
int rt_port_vr(unsigned vr, int *port);
void rt_init(rt_instance *m, rt_log_fn log, void *log_ctx, int me);
/* check the parameters and start values and activate the fit: 0 or RT_ERROR (logged) */
int rt_select(rt_instance *m);
int rt_set_real(rt_instance *m, unsigned vr, double value);
int rt_get_real(rt_instance *m, unsigned vr, double *value);
int rt_set_string(rt_instance *m, unsigned vr, const char *value);
int rt_get_string(rt_instance *m, unsigned vr, const char **value);
int rt_get_integer(rt_instance *m, unsigned vr, int *value);
/* co-simulation step from t over h with the force cubic u; RT_OK or RT_DISCARD (logged) */
int rt_do_step(rt_instance *m, double t, double h);
/* model exchange */
void rt_me_outputs(rt_instance *m);
void rt_derivatives(const rt_instance *m, double *dx);
/* the RT_NX model-exchange states: modal states, then (one wheel) the filter's Fm, Fm' */
void rt_get_states(rt_instance *m, double *x);
void rt_set_states(rt_instance *m, const double *x);
void rt_state_nominals(const rt_instance *m, double *x);
int rt_set_state_data(rt_instance *m, const rt_data *d);
void rt_log(rt_instance *m, int status, const char *category, const char *fmt, ...);
int rt_serialize(const rt_data *d, unsigned char *bytes, size_t size);
int rt_deserialize(rt_data *d, const unsigned char *bytes, size_t size);
size_t rt_serialized_size(void);

#endif
