/* Heavy-top firmware: the exported torque controller and structure-preserving step in a
 * control loop, on a Cortex-M4F (single precision, parameters baked into the code).
 *
 * Every 40th call is logged as the bit patterns of its inputs and outputs, so the host
 * can re-evaluate each call in double precision and check it against rpgeom's running
 * error bound for single precision (tests/firmware/test_firmware.py). At the end the
 * firmware prints the relative energy drift of the closed loop and the final state, then,
 * for every exported function, its QEMU instruction count per call (SysTick under
 * -icount shift=0) and its measured stack use (painted stack).
 *
 * The calls go through the named entry points <name>_<f>_eval (rpgeom's stable API):
 * the work arrays are theirs, nothing is allocated, p is NULL (the parameters are baked). */
#include "board.h"
#include "heavy_top.h"

#ifndef N_STEPS
#define N_STEPS 400
#endif
#ifndef LOG_EVERY
#define LOG_EVERY 40
#endif
#define REPS 64

static void put_vec(const float *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        board_puts(" ");
        board_put_bits(v[i]);
    }
}

static int finite(const float *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(v[i] - v[i] == 0.0f)) { /* false for NaN and for +-inf */
            return 0;
        }
    }
    return 1;
}

/* One log line: "call <name> in <bits of the inputs but p> | out <bits of the outputs>". */
static void log_call(const char *name, const float *in, int n_in, const float *out, int n_out)
{
    board_puts("call ");
    board_puts(name);
    board_puts(" in");
    put_vec(in, n_in);
    board_puts(" | out");
    put_vec(out, n_out);
    board_puts("\n");
}

static void invariants(const float *z, float *out)
{
    (void)heavy_top_invariants_eval(z, 0, &out[0], &out[1], &out[2], &out[3]);
    log_call("invariants", z, 6, out, 4);
}

static uint32_t per_tick_x256;

/* "cost <name> instructions <per call> stack <bytes>" */
static void report(const char *name, uint32_t ticks, uint32_t stack)
{
    board_puts("cost ");
    board_puts(name);
    board_puts(" instructions ");
    board_put_uint((uint32_t)(((uint64_t)ticks * per_tick_x256 + 128u * REPS) / (256u * REPS)));
    board_puts(" stack ");
    board_put_uint(stack);
    board_puts("\n");
}

/* REPS calls timed on the instruction clock, the stack painted before them. */
#define MEASURE(name, call) do { \
        uintptr_t top_ = board_sp(); \
        uint32_t t0_; \
        int r_; \
        BOARD_STACK_PAINT(top_); \
        t0_ = board_ticks(); \
        for (r_ = 0; r_ < REPS; ++r_) { (void)(call); } \
        report(name, (board_ticks() - t0_) & 0xFFFFFFu, board_stack_used(top_)); \
    } while (0)

static void measure_all(const float *z, float dt)
{
    float out[36], res;
    MEASURE("rhs", heavy_top_rhs_eval(z, 0, out));
    MEASURE("jac", heavy_top_jac_eval(z, 0, out));
    MEASURE("hamiltonian_field", heavy_top_hamiltonian_field_eval(z, 0, out));
    MEASURE("dissipative_field", heavy_top_dissipative_field_eval(z, 0, out));
    MEASURE("invariants", heavy_top_invariants_eval(z, 0, &out[0], &out[1], &out[2], &out[3]));
    MEASURE("step_rk4", heavy_top_step_rk4_eval(z, 0, dt, out));
    MEASURE("step_midpoint", heavy_top_step_midpoint_eval(z, 0, dt, out, &res));
    MEASURE("torque", heavy_top_torque_eval(&z[0], &z[3], 0, out));
}

int main(void)
{
    float z[6] = {1.0f, 0.0f, 4.2f, 1.0f, 0.0f, 2.8f}; /* L(0), Gamma(0) */
    float z_next[7], torque[3], inv0[4], inv1[4], drift;
    const float dt = 0.05f;
    int k, i, ok = 1, unconverged = 0;

    board_ticks_start();
    per_tick_x256 = board_instructions_per_tick_x256();
    board_puts("rpgeom firmware: heavy_top on cortex-m4f\n");
    invariants(z, inv0);
    for (k = 0; k < N_STEPS; ++k) {
        int log = (k % LOG_EVERY == 0) || (k == N_STEPS - 1);
        /* the controller: measured L and Gamma in, torque on L out */
        (void)heavy_top_torque_eval(&z[0], &z[3], 0, torque);
        /* the closed loop advanced by one implicit-midpoint step; z_next[6] = residual */
        unconverged += heavy_top_step_midpoint_eval(z, 0, dt, z_next, &z_next[6]) != 0;
        if (log) {
            float step_in[7]; /* the step's inputs as logged: z, then dt */
            for (i = 0; i < 6; ++i) {
                step_in[i] = z[i];
            }
            step_in[6] = dt;
            log_call("torque", z, 6, torque, 3);
            log_call("step_midpoint", step_in, 7, z_next, 7);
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
    board_puts("\nunconverged steps ");
    board_put_uint((uint32_t)unconverged);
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
    board_puts("\ninstructions per tick x256 ");
    board_put_uint(per_tick_x256);
    board_puts("\n");
    measure_all(z, dt);
    board_puts(ok ? "status ok\n" : "status non-finite value\n");
    return ok ? 0 : 1;
}
