/* Drives the compiled master (fmu_src/master/railtrack_master.c, linked in) on a rigid
 * stand-in track (the rail does not move: its displacement stays w0), for valgrind: one
 * wheel and two wheels, 2000 steps each, and the CSV formatter.
 *
 * argv: the one-wheel constants (rt_hermite, 33 numbers), then the two-wheel maps
 * L0 (16), L1 (16), T0 (8), T1 (8), Wu (4), Wv (4) and h, Q, C_c, delta0, w0.
 * Prints the steps taken and the last contact forces. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "railtrack_master.h"

static double W0 = 1e-3, inputs[8];
static int fake_set(void *c, const unsigned *vr, size_t n, const double *v)
{
    size_t i;
    (void)c, (void)vr;
    for (i = 0; i < n && i < 8; i++)
        inputs[i] = v[i];
    return 0;
}
static int fake_do(void *c, double t, double h, int no_set)
{
    (void)c, (void)t, (void)h, (void)no_set;
    return 0;
}
static int fake_get(void *c, const unsigned *vr, size_t n, double *v)
{
    size_t i;
    (void)c, (void)vr;
    for (i = 0; i < n; i++)
        v[i] = i < n / 2 ? W0 : 0.0;
    return 0;
}
static int fake_get_state(void *c, void **s)
{
    (void)c;
    *s = &W0;
    return 0;
}
static int fake_set_state(void *c, void *s)
{
    (void)c, (void)s;
    return 0;
}

#define STEPS 2000

int main(int argc, char **argv)
{
    double par[200];
    int i, j;
    void *state = NULL;
    unsigned vr[16] = {0};
    rt_fmu f = {NULL, fake_set, fake_do, fake_get, fake_get_state, fake_set_state, &state, vr,
                vr, 4, 2};
    rt_hermite k;
    rt_error err = {0, 0, 0.0, 0.0};
    double *r = calloc(2 * (STEPS + 1), sizeof *r), *dr = calloc(2 * (STEPS + 1), sizeof *dr);
    double *cols[7], st[14], w0[2];
    int8_t *lost = calloc(2 * (STEPS + 1), 1), flags[2] = {0, 0};
    long got1, got2, n;
    char *buf;
    if (argc != 1 + 33 + 56 + 5 || !r || !dr || !lost)
        return 2;
    for (i = 1; i < argc; i++)
        par[i - 1] = strtod(argv[i], NULL);
    k.h = par[0], k.Q = par[1], k.C_c = par[2], k.delta0 = par[3], k.w0 = par[4];
    k.a = par[5], k.b = par[6], k.c = par[7], k.e = par[8], k.E = par[9], k.Bc = par[10];
    k.c4 = par[11], k.c3 = par[12], k.kd00 = par[13], k.kd01 = par[14], k.kv00 = par[15];
    k.kv01 = par[16], k.t20 = par[17], k.t21 = par[18], k.t30 = par[19], k.t31 = par[20];
    k.u20 = par[21], k.u21 = par[22], k.u30 = par[23], k.u31 = par[24];
    for (i = 0; i < 4; i++)
        k.Wu[i] = par[25 + i], k.Wv[i] = par[29 + i];
    for (i = 0; i < 7; i++)
        cols[i] = calloc(2 * (STEPS + 1), sizeof(double));
    st[0] = k.Q, st[1] = 0.0, st[2] = st[3] = st[4] = st[5] = 0.0;
    st[6] = cbrt(k.Q / k.C_c), st[7] = k.Q, st[8] = k.Q, st[9] = 0.0;
    got1 = rt_hermite_run(&f, &k, 0, STEPS, r, dr, 1, cols, lost, st, &err);
    printf("one %ld %.17g\n", got1, st[0]);
    {
        const double *m = par + 33;
        rt_wheels kw;
        w0[0] = w0[1] = W0;
        kw.N = 2, kw.h = m[56], kw.Q = m[57], kw.C_c = m[58], kw.delta0 = m[59];
        kw.w0 = w0, kw.L0 = m, kw.L1 = m + 16, kw.T0 = m + 32, kw.T1 = m + 40;
        kw.Wu = m + 48, kw.Wv = m + 52;
        f.n_in = 8, f.n_out = 4;
        for (j = 0; j < 2; j++)
            st[j] = kw.Q, st[2 + j] = 0.0, st[4 + j] = st[6 + j] = st[8 + j] = st[10 + j] = 0.0;
        st[12] = st[13] = kw.Q;
        got2 = rt_wheels_run(&f, &kw, 0, STEPS, r, dr, 2, cols, lost, st, flags, &err);
        printf("two %ld %.17g %.17g\n", got2, st[0], st[1]);
    }
    buf = malloc(64 * 34 + 64);
    n = buf ? rt_format_csv(cols[1], 8, 8, buf, 64 * 34 + 64) : -1;
    printf("csv %ld\n", n);
    free(buf);
    for (i = 0; i < 7; i++)
        free(cols[i]);
    free(r), free(dr), free(lost);
    return 0;
}
