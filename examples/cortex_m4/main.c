/* Heavy-top firmware: the exported torque controller and structure-preserving step in a
 * control loop, on a Cortex-M4F (single precision, parameters baked into the code).
 *
 * Every call is logged as the bit patterns of its inputs and outputs, so the host can
 * re-evaluate each call in double precision and check it against rpgeom's running error
 * bound for single precision (tests/firmware/test_firmware.py). At the end the firmware prints the
 * relative energy drift of the closed loop and the final state.
 *
 * All work arrays are static and sized by the header's *_SZ_* macros (+1: a size may be
 * 0); the generated functions are called with mem = 0. Nothing is allocated. */
#include "board.h"
#include "heavy_top.h"

#ifndef N_STEPS
#define N_STEPS 400
#endif
#ifndef LOG_EVERY
#define LOG_EVERY 40
#endif

#define CONTROL heavy_top_torque
#define STEP heavy_top_step_midpoint
#define INVARIANTS heavy_top_invariants
#define N_INV HEAVY_TOP_INVARIANTS_NNZ_OUT_0

/* One set of work arrays shared by every call (the calls never overlap); the _MAX_
 * macros are maxima over the exported functions, at least 1. */
static const casadi_real *arg[HEAVY_TOP_MAX_SZ_ARG];
static casadi_real *res[HEAVY_TOP_MAX_SZ_RES];
static casadi_int iw[HEAVY_TOP_MAX_SZ_IW];
static casadi_real w[HEAVY_TOP_MAX_SZ_W];

static void put_vec(const casadi_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        board_puts(" ");
        board_put_bits(v[i]);
    }
}

static int finite(const casadi_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(v[i] - v[i] == 0.0f)) { /* false for NaN and for +-inf */
            return 0;
        }
    }
    return 1;
}

/* One log line: "call <name> in <bits of in[0..n_in)> | out <bits of out[0..n_out)>". */
static void log_call(const char *name, const casadi_real *in, int n_in,
                     const casadi_real *out, int n_out)
{
    board_puts("call ");
    board_puts(name);
    board_puts(" in");
    put_vec(in, n_in);
    board_puts(" | out");
    put_vec(out, n_out);
    board_puts("\n");
}

static void invariants(const casadi_real *z, casadi_real *out)
{
    arg[0] = z;
    res[0] = out;
    (void)INVARIANTS(arg, res, iw, w, 0);
    log_call("invariants", z, 6, out, N_INV);
}

int main(void)
{
    casadi_real z[6] = {1.0f, 0.0f, 4.2f, 1.0f, 0.0f, 2.8f}; /* L(0), Gamma(0) */
    casadi_real z_next[6], torque[3], inv0[N_INV];
    casadi_real inv1[N_INV], drift;
    const casadi_real dt = 0.05f;
    int k, i, ok = 1;

    board_puts("rpgeom firmware: heavy_top on cortex-m4f\n");
    invariants(z, inv0);
    for (k = 0; k < N_STEPS; ++k) {
        int log = (k % LOG_EVERY == 0) || (k == N_STEPS - 1);
        /* the controller: measured L and Gamma in, torque on L out */
        arg[0] = &z[0];
        arg[1] = &z[3];
        res[0] = torque;
        (void)CONTROL(arg, res, iw, w, 0);
        /* the closed loop advanced by one implicit-midpoint step */
        arg[0] = z;
        arg[1] = &dt;
        res[0] = z_next;
        (void)STEP(arg, res, iw, w, 0);
        if (log) {
            casadi_real step_in[7]; /* the step's inputs as logged: z, then dt */
            for (i = 0; i < 6; ++i) {
                step_in[i] = z[i];
            }
            step_in[6] = dt;
            log_call("torque", z, 6, torque, 3);
            log_call("step_midpoint", step_in, 7, z_next, 6);
        }
        ok = ok && finite(torque, 3) && finite(z_next, 6);
        for (i = 0; i < 6; ++i) {
            z[i] = z_next[i];
        }
    }
    invariants(z, inv1);
    drift = (inv1[0] - inv0[0]) / inv0[0];
    board_puts("steps ");
    board_put_uint((uint32_t)N_STEPS);
    board_puts("\nH0 ");
    board_put_float(inv0[0]);
    board_puts("\nH1 ");
    board_put_float(inv1[0]);
    board_puts("\nrelative energy drift ");
    board_put_float(drift);
    board_puts("\nfinal state");
    for (i = 0; i < 6; ++i) {
        board_puts("\n  ");
        board_put_float(z[i]);
    }
    board_puts(ok ? "\nstatus ok\n" : "\nstatus non-finite value\n");
    return ok ? 0 : 1;
}
