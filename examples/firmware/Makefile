# The firmware examples for both targets, built with the distribution's cross
# toolchains (Debian: gcc-arm-none-eabi libnewlib-arm-none-eabi; gcc-avr avr-libc).
#
#   qubegen codegen --float --out ../../build/float                    # the whole controller
#   make cortex-m4f CONTROLLER=../../build/float
#   qubegen codegen --float --balance-only --out ../../build/balance   # balance only
#   make atmega328p CONTROLLER=../../build/balance
#
# CONTROLLER is the folder with qube_controller.h and qube_controller.c: a
# float build on both targets (the Cortex-M4F's FPU is single precision,
# avr-gcc's double is 4 bytes), and on the ATmega328P the balance-only one
# (the whole controller's swing-up step takes 1.6 ms there: the loop stops
# at once). There is no default: generated/ holds the double
# build. OUT is where the ELF files go. The flags are those `make pil`
# measures with.

ifeq ($(strip $(CONTROLLER)),)
$(error CONTROLLER=DIR: the folder of a generated float controller (see the top of this Makefile))
endif
OUT ?= build

COMMON := -std=c99 -O2 -Wall -Wextra -Werror -ffp-contract=off \
          -ffunction-sections -fdata-sections -I. -I$(CONTROLLER)
ARM_CC := arm-none-eabi-gcc
ARM_FLAGS := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Wdouble-promotion
ARM_LDFLAGS := -nostartfiles --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections \
               -T cortex_m4f.ld
AVR_CC := avr-gcc
AVR_FLAGS := -mmcu=atmega328p -DF_CPU=16000000ul

ARM_ELF := $(OUT)/cortex_m4f_loop.elf $(OUT)/cortex_m4f_timer.elf
AVR_ELF := $(OUT)/atmega328p_loop.elf $(OUT)/atmega328p_timer.elf

.PHONY: all cortex-m4f atmega328p clean

all: cortex-m4f atmega328p
cortex-m4f: $(ARM_ELF)
atmega328p: $(AVR_ELF)

$(OUT):
	mkdir -p $(OUT)

$(OUT)/cortex_m4f_%.elf: cortex_m4f_%.c cortex_m4f_startup.c cortex_m4f.ld qube_platform.h \
                         $(CONTROLLER)/qube_controller.c $(CONTROLLER)/qube_controller.h | $(OUT)
	$(ARM_CC) $(COMMON) $(ARM_FLAGS) $(ARM_LDFLAGS) -Wl,-Map=$(@:.elf=.map) \
	    $< cortex_m4f_startup.c $(CONTROLLER)/qube_controller.c -lm -o $@

$(OUT)/atmega328p_%.elf: atmega328p_%.c qube_platform.h \
                         $(CONTROLLER)/qube_controller.c $(CONTROLLER)/qube_controller.h | $(OUT)
	$(AVR_CC) $(COMMON) $(AVR_FLAGS) -Wl,--gc-sections -Wl,-Map=$(@:.elf=.map) \
	    $< $(CONTROLLER)/qube_controller.c -lm -o $@

clean:
	rm -rf $(OUT)
