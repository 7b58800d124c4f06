/* A generic firmware for any rpgeom export on the MPS2 AN386 board (Cortex-M4F).
 *
 * The test writes cases.h: for every exported function, its argument-table entry point,
 * its input and output sizes and one input point (in a flat float table). The firmware
 * calls each function once and prints the bit patterns of its outputs, then calls it
 * REPS times on the instruction clock (SysTick under QEMU's -icount shift=0) with the
 * stack painted, and prints the instruction count per call and the stack used:
 *
 *   out <name> <bits...>
 *   cost <name> instructions <n> stack <bytes>
 *
 * Work arrays are static, sized by the header's _MAX_ macros; nothing is allocated. */
#include "board.h"
#include "cases.h"

#define REPS 16

static float out_buf[MAX_OUT];
static int iw[MAX_IW];
static float w[MAX_W];
static const float *arg[MAX_ARG];
static float *res[MAX_RES];

static void setup(const struct fn_case *c)
{
    int i, k = 0;
    for (i = 0; i < c->n_in; ++i) {
        arg[i] = &INPUTS[c->in_at + k];
        k += c->nnz_in[i];
    }
    for (i = 0, k = 0; i < c->n_out; ++i) {
        res[i] = &out_buf[k];
        k += c->nnz_out[i];
    }
}

static int total(const int *nnz, int n)
{
    int i, s = 0;
    for (i = 0; i < n; ++i) { s += nnz[i]; }
    return s;
}

int main(void)
{
    uint32_t per_tick_x256;
    int j, i;
    board_ticks_start();
    per_tick_x256 = board_instructions_per_tick_x256();
    for (j = 0; j < N_CASES; ++j) {
        const struct fn_case *c = &CASES[j];
        uintptr_t top;
        uint32_t t0, ticks, stack;
        int r;
        setup(c);
        if (c->fn(arg, res, iw, w, 0) < 0) {
            board_puts("status call failed\n");
            return 1;
        }
        board_puts("out ");
        board_puts(c->name);
        for (i = 0; i < total(c->nnz_out, c->n_out); ++i) {
            board_puts(" ");
            board_put_bits(out_buf[i]);
        }
        board_puts("\n");
        top = board_sp();
        BOARD_STACK_PAINT(top);
        t0 = board_ticks();
        for (r = 0; r < REPS; ++r) { (void)c->fn(arg, res, iw, w, 0); }
        ticks = (board_ticks() - t0) & 0xFFFFFFu;
        stack = board_stack_used(top);
        board_puts("cost ");
        board_puts(c->name);
        board_puts(" instructions ");
        board_put_uint((uint32_t)(((uint64_t)ticks * per_tick_x256 + 128u * REPS)
                                  / (256u * REPS)));
        board_puts(" stack ");
        board_put_uint(stack);
        board_puts("\n");
    }
    board_puts("status ok\n");
    return 0;
}
