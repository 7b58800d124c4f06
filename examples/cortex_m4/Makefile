# Build the heavy-top firmware for the emulated MPS2 AN386 board (Cortex-M4F) and run it.
#
#   rpgeom codegen heavy_top --target cortex-m4f --out gen   # the exported C (gen/)
#   make                                                     # firmware.elf, sizes, stack use
#   make run                                                 # run it in QEMU
#
# GEN is the export directory, BUILD where objects go. CFLAGS are the target's flags as
# rpgeom states them (rpgeom.compile.target.TARGETS["cortex-m4f"]).
GEN ?= gen
BUILD ?= build
CC = arm-none-eabi-gcc
CPU = -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
CFLAGS = $(CPU) -Os -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion \
         -Wdouble-promotion -Wmissing-prototypes -fno-math-errno \
         -ffunction-sections -fdata-sections -fstack-usage
LDFLAGS = $(CPU) -nostartfiles --specs=nano.specs -Wl,--gc-sections -T mps2_an386.ld
QEMU = qemu-system-arm -M mps2-an386 -nographic -icount shift=0,sleep=off \
       -semihosting-config enable=on,target=native

OBJS = $(BUILD)/main.o $(BUILD)/board.o $(BUILD)/heavy_top.o

all: $(BUILD)/firmware.elf

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/heavy_top.o: $(GEN)/heavy_top.c $(GEN)/heavy_top.h | $(BUILD)
	$(CC) $(CFLAGS) -I$(GEN) -c $< -o $@

$(BUILD)/%.o: %.c board.h $(GEN)/heavy_top.h | $(BUILD)
	$(CC) $(CFLAGS) -I$(GEN) -c $< -o $@

$(BUILD)/firmware.elf: $(OBJS) mps2_an386.ld
	$(CC) $(LDFLAGS) $(OBJS) -lm -o $@
	arm-none-eabi-size $@

run: $(BUILD)/firmware.elf
	timeout 60 $(QEMU) -kernel $<

clean:
	rm -rf $(BUILD)

.PHONY: all run clean
