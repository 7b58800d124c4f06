/* The few board services the firmware needs: reset, text output and exit, both through
 * ARM semihosting (QEMU: -semihosting-config enable=on,target=native). */
#ifndef BOARD_H
#define BOARD_H

#include <stdint.h>

/* Write a NUL-terminated string to the host's standard output. */
void board_puts(const char *s);
/* Write a float as its IEEE-754 bit pattern in hex (exact: the host reads it back
 * bit for bit) followed by a decimal rendering with 7 significant digits. */
void board_put_float(float x);
/* Write a float's IEEE-754 bit pattern only, as 0x%08x. */
void board_put_bits(float x);
/* Write an unsigned integer in decimal. */
void board_put_uint(uint32_t v);
/* Start SysTick as a free-running 24-bit down-counter on the processor clock. Under
 * QEMU with -icount shift=0 the virtual clock advances one nanosecond per instruction,
 * so SysTick ticks are a deterministic instruction count (board_instructions). */
void board_ticks_start(void);
/* Start SysTick as a periodic interrupt every `reload + 1` processor-clock ticks (25 MHz
 * on the MPS2 AN386): each interrupt calls board_tick_handler, which the firmware
 * defines. board_ticks then counts within the current period. */
void board_periodic_start(uint32_t reload);
void board_tick_handler(void);
/* Sleep until the next interrupt. */
void board_wait_for_interrupt(void);
/* SysTick ticks since board_ticks_start (modulo 2^24). */
uint32_t board_ticks(void);
/* Instructions per SysTick tick, measured once on a loop of known length (2 instructions
 * per iteration), scaled by 2^8 for resolution. */
uint32_t board_instructions_per_tick_x256(void);
/* The caller's stack pointer (board_sp is a leaf without a frame). */
uintptr_t board_sp(void);
/* Paint the 4 KiB below the stack pointer `top` (a macro: no call frame in the way);
 * board_stack_used(top) then returns how far below `top` anything has been written
 * since: the measured, not computed, stack use of the calls in between. */
#define BOARD_PAINT 0xA5A5A5A5u
#define BOARD_PAINT_WORDS 1024
#define BOARD_STACK_PAINT(top) do { \
        volatile uint32_t *paint_ = (volatile uint32_t *)(top); \
        int k_; \
        for (k_ = 1; k_ <= BOARD_PAINT_WORDS; ++k_) { *(paint_ - k_) = BOARD_PAINT; } \
    } while (0)
uint32_t board_stack_used(uintptr_t top);
/* End the emulation with this exit status (0 = success). */
void board_exit(int status);

#endif
