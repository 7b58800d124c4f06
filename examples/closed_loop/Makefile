# The closed loop on the emulated MPS2 AN386 board (Cortex-M4F).
#
#   python export.py      # gen/plant and gen/ctrl: the two exports
#   make                  # build/firmware.elf
#   make run              # run it in QEMU (instruction clock: -icount shift=0)
#
# CFLAGS/LDFLAGS are the target's as rpgeom states them
# (rpgeom.compile.target.TARGETS["cortex-m4f"].cflags and .ldflags).
GEN ?= gen
BUILD ?= build
BOARD = ../cortex_m4
CC = arm-none-eabi-gcc
CPU = -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
CFLAGS = $(CPU) -Os -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion \
         -Wdouble-promotion -Wmissing-prototypes -fno-math-errno \
         -ffunction-sections -fdata-sections -fstack-usage
LDFLAGS = $(CPU) --specs=nano.specs -Wl,--gc-sections -nostartfiles -T $(BOARD)/mps2_an386.ld
QEMU = qemu-system-arm -M mps2-an386 -nographic -icount shift=0,sleep=off \
       -semihosting-config enable=on,target=native
INC = -I$(GEN)/plant -I$(GEN)/ctrl -I$(BOARD)
OBJS = $(BUILD)/main.o $(BUILD)/board.o $(BUILD)/plant.o $(BUILD)/ctrl.o

all: $(BUILD)/firmware.elf

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/plant.o: $(GEN)/plant/plant.c | $(BUILD)
	$(CC) $(CFLAGS) $(INC) -c $< -o $@

$(BUILD)/ctrl.o: $(GEN)/ctrl/ctrl.c | $(BUILD)
	$(CC) $(CFLAGS) $(INC) -c $< -o $@

$(BUILD)/board.o: $(BOARD)/board.c $(BOARD)/board.h | $(BUILD)
	$(CC) $(CFLAGS) $(INC) -c $< -o $@

$(BUILD)/main.o: main.c $(GEN)/plant/plant.h $(GEN)/ctrl/ctrl.h | $(BUILD)
	$(CC) $(CFLAGS) $(INC) -c $< -o $@

$(BUILD)/firmware.elf: $(OBJS) $(BOARD)/mps2_an386.ld
	$(CC) $(LDFLAGS) $(OBJS) -lm -o $@
	arm-none-eabi-size $@

run: $(BUILD)/firmware.elf
	timeout 120 $(QEMU) -kernel $<

clean:
	rm -rf $(BUILD)

.PHONY: all run clean
