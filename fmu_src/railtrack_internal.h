/* RailTrack native FMU: what the track model's own files share, beyond the interface of
 * railtrack_model.h (which the FMI files include; they do not include this one).
 *
 *   railtrack_model.c  the pads' grids (blend, static curve, per-wheel static deflections),
 *                      initialisation, activation, the parameter checks; defines the fit
 *                      tables of railtrack_fits.h (RT_FITS_DATA), the others read them
 *   railtrack_step.c   the exact step coefficients and co-simulation
 *   railtrack_vars.c   model exchange, the variables, the FMU state and its serialisation
 */
#ifndef RAILTRACK_INTERNAL_H
#define RAILTRACK_INTERNAL_H

#include "railtrack_model.h"

/* railtrack_model.c */
/* the blend at F: the interval j of the pad's grid and the weight lam of fit j + 1 */
int rt_blend(const rt_pad *pad, double F, double *lam);
/* w0 (m) of port p at the common load F, and (slope != NULL) dw0/dF (m/N) */
double rt_static_curve(const rt_pad *pad, double F, int p, double *slope);
#if RT_NP > 1
/* the static matrix S (m/N) of the blend at the common load F */
void rt_static_matrix(const rt_pad *pad, double F, double S[RT_NP][RT_NP]);
#endif
/* the static deflections w0 (m) under the per-wheel loads L (N) */
void rt_wheel_deflections(const rt_pad *pad, const double L[RT_NP], double w0[RT_NP]);
/* the pad and load (*F) the calculated parameters describe */
const rt_pad *rt_shown_pad(const rt_instance *m, double *F);
/* the static deflection (m) of port p that the calculated parameters show */
double rt_shown_deflection(const rt_instance *m, const rt_pad *pad, double F, int p);
/* the order of the fixed-load blend at F */
int rt_blend_order(const rt_pad *pad, double F);
/* the derived data of d.pad_index, d.static_load, d.filter_hz, d.loads */
void rt_activate(rt_instance *m);

/* railtrack_step.c */
/* the scheduled outputs d.disp, d.vel at the filtered loads */
void rt_sched_outputs(rt_instance *m);

#endif
