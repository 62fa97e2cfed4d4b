/* RailTrack bay FMUs: the track under a wheel rolling over discrete supports (docs/model.md,
 * the bay-scheduled model; railtrack.statespace.bayscheduled is the same model in Python).
 *
 *     q' = A q + B (F - Q),    w = w0(xi) + C(xi) q,    xi = (x mod d)/d,
 *
 * A, B common to the whole bay (real modal form: 1x1 and 2x2 blocks [[a, b], [-b, a]]),
 * C(xi) and w0(xi) blended between the knots of the bay fit with non-negative weights that
 * sum to 1: u = sin^2(pi xi), knots 0 = u_0 < ... < u_K = 1, C = (1 - lam) C_j + lam C_j+1,
 * lam = (u - u_j)/(u_j+1 - u_j) (railtrack.statespace.bayfits). Only the output depends on
 * the wheel position x, so the state never jumps when the wheel moves.
 *
 * Co-simulation: over a step the force is the Taylor cubic of contact_force and its rates
 * (as in the one-wheel FMUs), the wheel position the Taylor cubic of wheel_position and
 * wheel_speed (FMI 2.0: also fmi2SetRealInputDerivatives on wheel_position, orders 1-3); the
 * state is stepped exactly per modal block (exponential-integral functions phi_k), the
 * outputs are taken at the step's end position:
 *     rail_displacement = w0(xi) + delta(xi; V) + C(xi) q,
 *     rail_velocity = (V/d) (w0'(xi) + delta'(xi; V) + C'(xi) q) + C(xi) (A q + B (F - Q)),
 * the first term the convection of the frozen deflection shapes past the contact; delta the
 * moving static load (docs/model.md (12.4)), a Fourier series over the bay whose
 * coefficients are tabulated in V (wheel_speed) and interpolated (Catmull-Rom).
 *
 * The FMI 2.0 / 3.0 interfaces are the one-wheel FMUs' (railtrack_fmi2.c, railtrack_fmi3.c):
 * they include "railtrack_model.h", which in a bay FMU's sources is a generated one-line file
 * including this header; this header provides the same rt_* functions and rt_instance fields.
 *
 * C99, no global mutable state, no allocation and no I/O in the stepping path.
 */
#ifndef RAILTRACK_BAY_MODEL_H
#define RAILTRACK_BAY_MODEL_H

#include <stddef.h>

#include "railtrack_bay_fits.h"

/* value references: 0..13 as in the one-wheel FMUs, 14 the FMI 3.0 time, then the bay's */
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
    RT_VR_FILTER = 13,        /* load_filter_frequency: 0 only (the fits are at one load) */
    RT_VR_TIME = 14,          /* FMI 3.0 independent variable; unused in 2.0 */
    RT_VR_POSITION = 15,      /* wheel_position, m, input */
    RT_VR_SPEED = 16,         /* wheel_speed, m/s, input: d wheel_position / dt */
    RT_VR_BAY = 17,           /* bay, m, calculated parameter */
    RT_VR_SUPPORT = 18,       /* support, String: "discrete" */
    RT_VR_BEAM = 19,          /* beam, String */
    RT_VR_STATE0 = 20,        /* model exchange: states, then their derivatives */
    RT_VR_DER0 = RT_VR_STATE0 + RT_NX,
    RT_VR_END = RT_VR_DER0 + RT_NX
};

/* what rt_port_vr says: a Taylor-cubic input (force: port 0, wheel position: port 1) */
enum { RT_P_FORCE = 0 };

enum { RT_OK = 0, RT_WARNING = 1, RT_DISCARD = 2, RT_ERROR = 3 };

enum { RT_INSTANTIATED = 0, RT_INIT_MODE = 1, RT_RUNNING = 2, RT_TERMINATED = 3 };

#define RT_CACHE 4
#define RT_PAD_LEN 32
#define RT_MSG_LEN 400

typedef void (*rt_log_fn)(void *ctx, int status, const char *category, const char *message);

typedef struct {
    double h;
    double E[RT_MAX_BLOCKS][2];        /* e^{mu h} */
    double G[RT_MAX_BLOCKS][4][2];     /* beta h^{k+1} phi_{k+1}(mu h), k = 0..3 */
} rt_coeffs;

/* everything an FMU state holds (plain data: copied and serialised as it is) */
typedef struct {
    char pad[RT_PAD_LEN];
    int pad_too_long;
    int phase;
    int pad_index;                     /* -1: none selected yet */
    int force_set;                     /* contact_force set by the host (else: static_load) */
    double static_load;
    double filter_hz;
    double u[4][2];                    /* [k][0]: contact force (N) and its rates 1..3;
                                        * [k][1]: wheel position (m) and its rates 1..3 */
    double x[RT_NX];
    double time;
    double disp, vel;                  /* outputs at `time` */
    double position0;                  /* wheel position at exit-initialisation, m */
} rt_data;

typedef struct {
    rt_data d;
    const rt_bay_fit *fit;             /* the selected pad's fit (NULL: none) */
    double CB[RT_MAX_KNOTS];           /* C_j B per knot: direct feed-through of the velocity */
    double CA[RT_MAX_KNOTS][RT_NX];    /* C_j A per knot */
    rt_coeffs cache[RT_CACHE];
    int cache_next;
    double ms_v;                       /* |speed| of ms_c, m/s (NaN: none yet) */
    double ms_c[RT_MS_HARM][2];        /* the moving static load's coefficients at ms_v, m */
    int me;
    rt_log_fn log;
    void *log_ctx;
    char msg[RT_MSG_LEN];
} rt_instance;

int rt_port_vr(unsigned vr, int *port);
void rt_init(rt_instance *m, rt_log_fn log, void *log_ctx, int me);
int rt_select(rt_instance *m);
int rt_set_real(rt_instance *m, unsigned vr, double value);
int rt_get_real(rt_instance *m, unsigned vr, double *value);
int rt_set_string(rt_instance *m, unsigned vr, const char *value);
int rt_get_string(rt_instance *m, unsigned vr, const char **value);
int rt_get_integer(rt_instance *m, unsigned vr, int *value);
int rt_do_step(rt_instance *m, double t, double h);
void rt_me_outputs(rt_instance *m);
void rt_derivatives(const rt_instance *m, double *dx);
/* the RT_NX model-exchange states (the interfaces' Get/SetContinuousStates) and their
 * nominal magnitudes */
void rt_get_states(rt_instance *m, double *x);
void rt_set_states(rt_instance *m, const double *x);
void rt_state_nominals(const rt_instance *m, double *x);
int rt_set_state_data(rt_instance *m, const rt_data *d);
void rt_log(rt_instance *m, int status, const char *category, const char *fmt, ...);
int rt_serialize(const rt_data *d, unsigned char *bytes, size_t size);
int rt_deserialize(rt_data *d, const unsigned char *bytes, size_t size);
size_t rt_serialized_size(void);

#endif
