/* The harness's compiled loop (railtrack_master.c): the types its callers share with it.
 * railtrack/timedomain/compiled.py mirrors them with ctypes (their field order is the
 * contract between the two); tests/c_host/master_host.c includes this header. */
#ifndef RAILTRACK_MASTER_H
#define RAILTRACK_MASTER_H

#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32)
#define RT_EXPORT __declspec(dllexport)
#else
#define RT_EXPORT __attribute__((visibility("default")))
#endif

typedef int (*rt_set_real)(void *, const unsigned *, size_t, const double *);
typedef int (*rt_do_step)(void *, double, double, int);
typedef int (*rt_get_real)(void *, const unsigned *, size_t, double *);
typedef int (*rt_get_state)(void *, void **);
typedef int (*rt_set_state)(void *, void *);

/* The FMU: instance, functions, the FMU-state slot (the caller's), value references of the
 * four Taylor inputs and the two outputs (rail displacement, rail velocity). */
typedef struct {
    void *component;
    rt_set_real set_real;
    rt_do_step do_step;
    rt_get_real get_real;
    rt_get_state get_state;
    rt_set_state set_state;
    void **state;
    const unsigned *vr_in;  /* n_in: the ports' forces, then their rates 1..3 */
    const unsigned *vr_out; /* n_out: the ports' rail displacements, then velocities */
    size_t n_in, n_out;
} rt_fmu;

/* Per-step-size constants (schemes.py, _HermiteStep) and the run's constants. */
typedef struct {
    double h, Q, C_c, delta0, w0;
    double a, b, c, e, E, Bc, c4, c3;
    double kd00, kd01, kv00, kv01;
    double t20, t21, t30, t31, u20, u21, u30, u31;
    double Wu[4], Wv[4];
} rt_hermite;

/* What failed, for the caller's message: the call (1 step, 2 save state, 3 restore state),
 * its status, the time and the force of the step. */
typedef struct {
    int call, status;
    double t, force;
} rt_error;

#define RT_MAX_WHEELS 16

/* Per-step-size maps of N wheels (cosim_wheels._Maps) and the run's constants; matrices
 * row-major: L0, L1 (2N, 2N), T0, T1 (4, 2). */
typedef struct {
    long N;
    double h, Q, C_c, delta0;
    const double *w0, *L0, *L1, *T0, *T1, *Wu, *Wv;
} rt_wheels;

RT_EXPORT long rt_hermite_run(const rt_fmu *f, const rt_hermite *k, long k0, long k1,
                              const double *r_nodes, const double *dr_nodes, long every,
                              double *const *cols, int8_t *lost, double *st, rt_error *err);
RT_EXPORT long rt_wheels_run(const rt_fmu *f, const rt_wheels *k, long k0, long k1,
                             const double *r_nodes, const double *dr_nodes, long every,
                             double *const *cols, int8_t *lost, double *st,
                             int8_t *lost_since, rt_error *err);
RT_EXPORT long rt_format_csv(const double *data, long rows, long ncols, char *buf,
                             long size);

#endif
