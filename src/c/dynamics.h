/*
 * dynamics.h: batch loops of the shoulder's kinetics (hand-written) over the generated
 * kernels shoulder_gen_inverse_dynamics and shoulder_gen_inverse_dynamics_forces
 * (derivation/dynamics.py; generated/EQUATIONS.md, 'Equations of motion').
 *
 * Per sample i (row-major, n rows): theta[3 i..] rad (ZYX), theta_dot rad/s, theta_ddot
 * rad/s^2.  load[9] = inertia about the rotation centre I_xx, I_xy, I_xz, I_yy, I_yz, I_zz
 * (kg m^2) and first moment m c (kg m), moving frame; gravity[3] m/s^2, base frame.
 * torque[3 i..]: the base-frame torque about the centre the legs must apply (N m);
 * forces[4 i..] = min_norm + preload * direction (N, + = push), with min_norm the
 * minimum-norm leg forces J (J^T J)^-1 torque and direction the unit preload direction
 * (J = d rho / d omega; torque = J^T forces).  min_norm and direction may be NULL.
 * No output may overlap an input.  C99, <math.h> only, re-entrant.
 */
#ifndef SHOULDER_DYNAMICS_H
#define SHOULDER_DYNAMICS_H

#include <stddef.h>

#include "shoulder_gen.h"

#ifdef __cplusplus
extern "C" {
#endif

void shoulder_inverse_dynamics_batch(size_t n, const double *theta, const double *theta_dot,
                                     const double *theta_ddot, const double load[9],
                                     const double gravity[3], double *torque);

void shoulder_inverse_dynamics_forces_batch(const shoulder_coefficients *c, size_t n,
                                            const double *theta, const double *theta_dot,
                                            const double *theta_ddot, const double load[9],
                                            const double gravity[3], double preload,
                                            double *torque, double *forces, double *min_norm,
                                            double *direction);

#ifdef __cplusplus
}
#endif

#endif
