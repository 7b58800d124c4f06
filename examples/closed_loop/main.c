/* Closed-loop attitude control on a Cortex-M4F (QEMU's MPS2 AN386), built from rpgeom's
 * metriplectic structure.
 *
 * Plant: the free rigid body dL/dt = L x Omega, Omega_i = L_i / I_i, I = (1, 2, 3),
 * advanced by its exported implicit-midpoint step (plant_step_midpoint_eval; conservative:
 * exported with lam = 0). Controller: the rigid body's own dissipative bracket term
 * (ctrl_dissipative_field_eval, exported with lam = 0.5) applied as a control torque. It
 * keeps the energy H and grows |L|^2, so it drives the body to a pure spin about the axis
 * of largest inertia, e3: the metriplectic relaxation, used as dissipation injection.
 *
 * The control task runs from the SysTick interrupt at a fixed rate, 50 Hz of the board's
 * (virtual) clock: torque from the measured L, held over the period (zero-order hold),
 * then one plant step. Each task reports its QEMU instruction count (SysTick ticks within
 * the period under -icount shift=0, 40 instructions a tick at 25 MHz). */
#include "board.h"
#include "ctrl.h"
#include "plant.h"

#define N_STEPS 2000
#define LOG_EVERY 100
#define RATE_HZ 50u
#define CLOCK_HZ 25000000u
#define PERIOD (CLOCK_HZ / RATE_HZ)

static volatile uint32_t pending;

void board_tick_handler(void) { ++pending; }

static float L[3] = {0.3f, 1.5f, 0.2f};
static const float dt = 1.0f / (float)RATE_HZ;

/* One control period: returns the plant step's convergence flag. */
static int control_task(void)
{
    float torque[3], next[3], residual;
    int i, flag;
    (void)ctrl_dissipative_field_eval(L, 0, torque);
    flag = plant_step_midpoint_eval(L, 0, dt, next, &residual);
    for (i = 0; i < 3; ++i) {
        L[i] = next[i] + dt * torque[i];
    }
    return flag;
}

static void put_state(int k, uint32_t instructions)
{
    int i;
    board_puts("step ");
    board_put_uint((uint32_t)k);
    for (i = 0; i < 3; ++i) {
        board_puts(" ");
        board_put_bits(L[i]);
    }
    board_puts(" instructions ");
    board_put_uint(instructions);
    board_puts("\n");
}

int main(void)
{
    uint32_t per_tick_x256, worst = 0, missed = 0;
    int k, unconverged = 0;
    board_ticks_start();
    per_tick_x256 = board_instructions_per_tick_x256();
    board_puts("rpgeom closed loop: rigid body, dissipation injection to e3, 50 Hz\n");
    {   /* the control task timed on the free-running counter, 16 calls, state restored */
        float saved[3] = {L[0], L[1], L[2]};
        uint32_t t0 = board_ticks();
        for (k = 0; k < 16; ++k) {
            (void)control_task();
        }
        board_puts("control step instructions (16 calls, free-running clock) ");
        board_put_uint((uint32_t)(((uint64_t)((board_ticks() - t0) & 0xFFFFFFu)
                                   * per_tick_x256 + 128u * 16u) / (256u * 16u)));
        board_puts("\n");
        L[0] = saved[0];
        L[1] = saved[1];
        L[2] = saved[2];
    }
    put_state(0, 0);
    board_periodic_start(PERIOD - 1u);
    for (k = 1; k <= N_STEPS; ++k) {
        uint32_t t0, instructions;
        while (pending == 0u) {
            board_wait_for_interrupt();
        }
        missed += pending - 1u;  /* more than one period went by: a deadline was missed */
        pending = 0u;
        t0 = board_ticks();
        unconverged += control_task() != 0;
        /* ticks within the period, modulo the period: the counter may be read just
         * before a reload that QEMU has not shown yet */
        instructions = (uint32_t)(((uint64_t)((board_ticks() + PERIOD - t0) % PERIOD)
                                   * per_tick_x256) / 256u);
        worst = instructions > worst ? instructions : worst;
        if (k % LOG_EVERY == 0) {
            put_state(k, instructions);
        }
    }
    board_puts("worst instructions per control step ");
    board_put_uint(worst);
    board_puts("\nmissed deadlines ");
    board_put_uint(missed);
    board_puts("\nunconverged steps ");
    board_put_uint((uint32_t)unconverged);
    board_puts(missed == 0u && unconverged == 0 ? "\nstatus ok\n" : "\nstatus failed\n");
    return 0;
}
