/* Complex helpers and the phi-functions of the exact modal step, shared by the one-wheel
 * model (railtrack_step.c) and the bay model (railtrack_bay_model.c). C99, header only:
 * static functions, no state. */
#ifndef RAILTRACK_PHI_H
#define RAILTRACK_PHI_H

#include <math.h>

typedef struct { double re, im; } cplx;

static inline cplx cmul(cplx a, cplx b)
{
    cplx r = {a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re};
    return r;
}

/* a / b by Smith's method: |b|^2 would overflow for the z = mu h of a very long step */
static inline cplx cdiv(cplx a, cplx b)
{
    cplx r;
    if (fabs(b.re) >= fabs(b.im)) {
        double q = b.im / b.re, d = b.re + b.im * q;
        r.re = (a.re + a.im * q) / d;
        r.im = (a.im - a.re * q) / d;
    } else {
        double q = b.re / b.im, d = b.re * q + b.im;
        r.re = (a.re * q + a.im) / d;
        r.im = (a.im * q - a.re) / d;
    }
    return r;
}

/* phi_1..phi_4 of z = mu h and e^z; phi_j(z) = sum_i z^i / (i + j)! */
static inline void phis(cplx z, cplx *ez, cplx phi[4])
{
    static const double inv_fact[4] = {1.0, 1.0, 0.5, 1.0 / 6.0};   /* 1/0! .. 1/3! */
    double r = hypot(z.re, z.im);
    double er = exp(z.re), c = cos(z.im), s = sin(z.im);
    ez->re = er * c;
    ez->im = er * s;
    if (r < 1.0) {
        /* phi_4 by its series (|z|^24 / 28! < 1e-29), the lower ones by phi_j = 1/j! + z phi_{j+1} */
        double coef[24];
        double f = 1.0;
        for (int i = 1; i <= 4; i++)
            f *= i;
        for (int i = 0; i < 24; i++) {      /* 1/(i+4)! */
            f *= (i == 0) ? 1.0 : (double)(i + 4);
            coef[i] = 1.0 / f;
        }
        cplx p = {coef[23], 0.0};
        for (int i = 22; i >= 0; i--) {
            p = cmul(p, z);
            p.re += coef[i];
        }
        phi[3] = p;
        for (int j = 2; j >= 0; j--) {
            phi[j] = cmul(z, phi[j + 1]);
            phi[j].re += inv_fact[j + 1];
        }
    } else {
        /* e^z - 1 without cancellation: expm1(x) cos y - 2 sin^2(y/2) + i e^x sin y */
        double sh = sin(0.5 * z.im);
        cplx em1 = {expm1(z.re) * c - 2.0 * sh * sh, er * s};
        phi[0] = cdiv(em1, z);
        for (int j = 1; j < 4; j++) {
            cplx t = phi[j - 1];
            t.re -= inv_fact[j];
            phi[j] = cdiv(t, z);
        }
    }
}

/* The input gains of one modal block over a step h, G[j] = beta phi_{j+1} hk h^j (j = 0..3,
 * re and im): the response to the j-th Taylor coefficient of the force, from the
 * phi-functions of mu h and beta = (B1, B2); hk the first factor (h, or h e_f when the
 * force is filtered) */
static inline void block_gains(cplx beta, const cplx phi[4], double hk, double h,
                               double G[4][2])
{
    for (int j = 0; j < 4; j++) {
        cplx g = cmul(beta, phi[j]);
        G[j][0] = g.re * hk;
        G[j][1] = g.im * hk;
        hk *= h;
    }
}

#endif
