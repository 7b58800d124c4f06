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
/* End the emulation with this exit status (0 = success). */
void board_exit(int status);

#endif
