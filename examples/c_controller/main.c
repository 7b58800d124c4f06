/*
 * A bare C control loop on rpgeom's C export of the metriplectic heavy top.
 *
 * State z = (L1, L2, L3, G1, G2, G3), parameters p = (I1, I3, xi, lam).  Each
 * step advances z by the implicit midpoint rule (heavy_top_step_midpoint: a
 * fixed number of Newton iterations, so each call has a bounded cost), then
 * evaluates the control torque heavy_top_torque(L, Gamma, p) -- the dissipative
 * part of dL/dt, 4 C'(Gamma.L) M (Gamma), which aligns the body without spending
 * energy -- and the invariants (H, S, Casimirs).  The midpoint rule conserves the quadratic
 * energy H, so the printed energy drift is at rounding level.
 *
 * No dynamic memory: every array is static and sized by the header macros.
 *
 * Usage: ./controller [steps [dt [report_every]]]   (defaults 2000 0.01 500)
 */
#include <stdio.h>
#include <stdlib.h>
#include <math.h>

#include "heavy_top.h"

static casadi_int iw[HEAVY_TOP_MAX_SZ_IW];
static casadi_real w[HEAVY_TOP_MAX_SZ_W];
static const casadi_real *arg[HEAVY_TOP_MAX_SZ_ARG];
static casadi_real *res[HEAVY_TOP_MAX_SZ_RES];

/* Figure-1 initial state and parameters. */
static casadi_real z[HEAVY_TOP_N_STATE] = {1.0, 0.0, 4.2, 1.0, 0.0, 2.8};
static const casadi_real p[HEAVY_TOP_N_PARAM] = {1.0, 2.0, 1.0, 0.1};
static casadi_real z_next[HEAVY_TOP_STEP_MIDPOINT_NNZ_OUT_0];
static casadi_real tau[HEAVY_TOP_TORQUE_NNZ_OUT_0];
static casadi_real inv[HEAVY_TOP_INVARIANTS_N_OUT];

/* Output 0 of the invariants function is the energy H. */
static int invariants(void)
{
    int i;
    arg[0] = z;
    arg[1] = p;
    for (i = 0; i < HEAVY_TOP_INVARIANTS_N_OUT; ++i) res[i] = &inv[i];
    return heavy_top_invariants(arg, res, iw, w, 0);
}

/* The controller's inputs: the measured L = z[0..2] and Gamma = z[3..5]. */
static int torque(void)
{
    arg[0] = &z[0];
    arg[1] = &z[3];
    arg[2] = p;
    res[0] = tau;
    return heavy_top_torque(arg, res, iw, w, 0);
}

/* The generated code may read inputs after writing outputs: never alias them. */
static int step(const casadi_real *dt)
{
    int i;
    arg[0] = z;
    arg[1] = p;
    arg[2] = dt;
    res[0] = z_next;
    if (heavy_top_step_midpoint(arg, res, iw, w, 0) != 0) return 1;
    for (i = 0; i < HEAVY_TOP_N_STATE; ++i) z[i] = z_next[i];
    return 0;
}

int main(int argc, char **argv)
{
    long steps = argc > 1 ? strtol(argv[1], NULL, 10) : 2000;
    casadi_real dt = argc > 2 ? (casadi_real)strtod(argv[2], NULL) : (casadi_real)0.01;
    long every = argc > 3 ? strtol(argv[3], NULL, 10) : 500;
    double h0, drift = 0.0;
    long k;
    int i;

    if (steps < 0 || every <= 0) {
        fprintf(stderr, "usage: %s [steps [dt [report_every]]]\n", argv[0]);
        return 2;
    }
    if (invariants() != 0) return 1;
    h0 = (double)inv[0];
    for (k = 1; k <= steps; ++k) {
        if (step(&dt) != 0 || invariants() != 0 || torque() != 0) {
            fprintf(stderr, "generated function failed at step %ld\n", k);
            return 1;
        }
        if (fabs((double)inv[0] - h0) > drift) drift = fabs((double)inv[0] - h0);
        if (k % every == 0 || k == steps) {
            printf("t %.17g H %.17g torque %.17g %.17g %.17g\n", (double)k * (double)dt,
                   (double)inv[0], (double)tau[0], (double)tau[1], (double)tau[2]);
        }
    }
    printf("final_state");
    for (i = 0; i < HEAVY_TOP_N_STATE; ++i) printf(" %.17g", (double)z[i]);
    printf("\nenergy_drift %.3e\n", drift / fabs(h0));
    return 0;
}
