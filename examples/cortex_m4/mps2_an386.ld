/* Memory map of the MPS2 AN386 board (Cortex-M4F) as QEMU models it (-M mps2-an386):
 * 4 MiB of code SRAM at 0x00000000 (the vector table sits at its start, VTOR = 0) and
 * 4 MiB of data SRAM at 0x20000000. The stack grows down from the top of the data SRAM.
 * No heap: the firmware allocates nothing. */
ENTRY(reset_handler)

MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  DATA (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

_stack_top = ORIGIN(DATA) + LENGTH(DATA);

SECTIONS
{
  .text :
  {
    KEEP(*(.vectors))
    *(.text*)
    *(.rodata*)
    . = ALIGN(4);
  } > CODE

  .ARM.exidx : { *(.ARM.exidx*) } > CODE

  _data_load = LOADADDR(.data);
  .data :
  {
    _data_start = .;
    *(.data*)
    . = ALIGN(4);
    _data_end = .;
  } > DATA AT > CODE

  .bss (NOLOAD) :
  {
    _bss_start = .;
    *(.bss*)
    *(COMMON)
    . = ALIGN(4);
    _bss_end = .;
  } > DATA
}
