# Firmware build: host build (core + sim + host port), C unit tests under sanitizers, fuzz harness, Cortex-M builds
# (the board image and the processor-in-the-loop images for QEMU).
# Each part lives in its own fragment so the pieces stay small; `make -C firmware help` lists the targets.
BUILD ?= build
CC ?= cc
CSTD := -std=c11
WARN := -Wall -Wextra -Werror -Wshadow -Wconversion -Wno-sign-conversion
CFLAGS_COMMON := $(CSTD) $(WARN) -O2 -g

.PHONY: all host test fuzz mcu pil clean help
all: host

include core/core.mk
-include sim/sim.mk
-include port/host/host.mk
-include port/host/bus.mk
-include port/mcu/mcu.mk
-include port/pil/pil.mk
-include tests/tests.mk

clean:
	rm -rf $(BUILD)

help:
	@echo "targets: host (fin-sim, fin-calib), test (cmocka under ASan/UBSan), fuzz, mcu (arm-none-eabi: fin-mcu + pil), pil (QEMU images), clean"
