/* Board services for the MPS2 AN386 model: vector table, reset, semihosting output.
 *
 * No C library is needed for any of it: reset copies .data and clears .bss itself, the
 * output is formatted here with integer arithmetic only (printf would promote floats to
 * double and pull in soft-float double helpers). */
#include "board.h"

#include <stdint.h>

extern uint32_t _data_load, _data_start, _data_end, _bss_start, _bss_end, _stack_top;
int main(void);
void reset_handler(void);
void fault_handler(void);

#define SYS_WRITE0 0x04u
#define SYS_EXIT_EXTENDED 0x20u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

static uint32_t semihost(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void board_puts(const char *s) { (void)semihost(SYS_WRITE0, s); }

void board_exit(int status)
{
    uint32_t block[2];
    block[0] = ADP_STOPPED_APPLICATION_EXIT;
    block[1] = (uint32_t)status;
    (void)semihost(SYS_EXIT_EXTENDED, block);
    for (;;) {
    }
}

void board_put_uint(uint32_t v)
{
    char buf[11];
    int i = 10;
    buf[i] = '\0';
    do {
        buf[--i] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v != 0u && i > 0);
    board_puts(&buf[i]);
}

static void put_hex32(uint32_t v)
{
    static const char digits[] = "0123456789abcdef";
    char buf[11];
    int k;
    buf[0] = '0';
    buf[1] = 'x';
    for (k = 0; k < 8; ++k) {
        buf[2 + k] = digits[(v >> (28 - 4 * k)) & 0xfu];
    }
    buf[10] = '\0';
    board_puts(buf);
}

/* Decimal rendering m.mmmmmm e±xx, from the float alone (scaled in float arithmetic:
 * for display only; the hex bits are what the host compares). */
static void put_decimal(float x)
{
    char buf[20];
    int n = 0, e = 0, k;
    uint32_t digits;
    if (x != x) {
        board_puts("nan");
        return;
    }
    if (x < 0.0f) {
        buf[n++] = '-';
        x = -x;
    }
    if (x > 3.4e38f) {
        buf[n] = '\0';
        board_puts(buf);
        board_puts("inf");
        return;
    }
    if (x != 0.0f) {
        while (x >= 10.0f) { x /= 10.0f; ++e; }
        while (x < 1.0f) { x *= 10.0f; --e; }
    }
    digits = (uint32_t)(x * 1000000.0f + 0.5f);
    if (digits >= 10000000u) { digits /= 10u; ++e; }
    buf[n++] = (char)('0' + (int)(digits / 1000000u));
    buf[n++] = '.';
    for (k = 100000; k >= 1; k /= 10) {
        buf[n++] = (char)('0' + (int)((digits / (uint32_t)k) % 10u));
    }
    buf[n++] = 'e';
    buf[n++] = e < 0 ? '-' : '+';
    if (e < 0) { e = -e; }
    buf[n++] = (char)('0' + e / 10);
    buf[n++] = (char)('0' + e % 10);
    buf[n] = '\0';
    board_puts(buf);
}

void board_put_bits(float x)
{
    union { float f; uint32_t u; } bits;
    bits.f = x;
    put_hex32(bits.u);
}

void board_put_float(float x)
{
    board_put_bits(x);
    board_puts(" ");
    put_decimal(x);
}

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define TICK_MASK 0xFFFFFFu

void board_ticks_start(void)
{
    SYST_RVR = TICK_MASK;
    SYST_CVR = 0u;
    SYST_CSR = 5u; /* enable, processor clock, no interrupt */
}

uint32_t board_ticks(void) { return (SYST_RVR - SYST_CVR) & TICK_MASK; }

void board_periodic_start(uint32_t reload)
{
    SYST_CSR = 0u;
    SYST_RVR = reload & TICK_MASK;
    SYST_CVR = 0u;
    SYST_CSR = 7u; /* enable, interrupt, processor clock */
}

void board_wait_for_interrupt(void) { __asm__ volatile("wfi" ::: "memory"); }

/* The firmware's periodic task; a firmware without one never enables the interrupt. */
__attribute__((weak)) void board_tick_handler(void) { fault_handler(); }


uint32_t board_instructions_per_tick_x256(void)
{
    uint32_t n = 200000u, t0 = board_ticks(), t1;
    /* 2 instructions per iteration: subs, bne */
    __asm__ volatile("1:\n\tsubs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
    t1 = board_ticks();
    return (uint32_t)((2u * 200000u * 256u) / ((t1 - t0) & TICK_MASK));
}

__attribute__((noinline, naked)) uintptr_t board_sp(void)
{
    __asm__ volatile("mov r0, sp\n\tbx lr");
}

uint32_t board_stack_used(uintptr_t top)
{
    volatile uint32_t *p = (volatile uint32_t *)top - BOARD_PAINT_WORDS;
    while ((uintptr_t)p < top && *p == BOARD_PAINT) { ++p; }
    return (uint32_t)(top - (uintptr_t)p);
}

void reset_handler(void)
{
    uint32_t *src = &_data_load, *dst = &_data_start;
    volatile uint32_t *cpacr = (volatile uint32_t *)0xE000ED88u;
    while (dst < &_data_end) { *dst++ = *src++; }
    for (dst = &_bss_start; dst < &_bss_end; ++dst) { *dst = 0u; }
    *cpacr |= 0xFu << 20; /* CP10 and CP11 full access: the FPU, before any float code */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    board_exit(main());
}

void fault_handler(void)
{
    board_puts("FAULT\n");
    board_exit(3);
}

/* Cortex-M vector table: initial stack pointer, reset, then the fault handlers. */
__attribute__((section(".vectors"), used))
static void (*const vectors[16])(void) = {
    (void (*)(void))(uintptr_t)&_stack_top, reset_handler,
    fault_handler, fault_handler, fault_handler, fault_handler, fault_handler,
    0, 0, 0, 0, fault_handler, fault_handler, 0, fault_handler, board_tick_handler,
};
