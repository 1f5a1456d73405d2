# Processor-in-the-loop images (QEMU netduinoplus2): the core + the plant + port/pil for the Cortex-M4F, with the
# MCU port's startup, clock, USART2 and fault code; included by firmware/Makefile (after port/mcu/mcu.mk).
# `make -C firmware pil` builds $(BUILD)/pil/fin-pil.elf and fin-pil-fault.elf (FIN_PIL_FAULT_INJECTION: the
# --inject-fault option the fault tests use) and prints their flash and RAM use. The plant is sim/'s sources
# unchanged; its parameters come from the generated table (sim/codegen.py), not from files.
PIL_BUILD_ID ?= fin-pil-$(shell git rev-parse --short HEAD 2>/dev/null || echo dev)
PIL_SIM_SRC := $(filter-out sim/fin_params.c,$(SIM_SRC)) sim/generated/fin_material_table.c
PIL_HOST_SRC := port/host/host_input.c port/host/host_truth.c port/host/host_fixture.c port/host/host_config.c
PIL_MCU_SRC := port/mcu/startup_stm32f4.c port/mcu/mcu_clock.c port/mcu/mcu_uart.c port/mcu/mcu_fault.c \
               port/mcu/mcu_fault_event.c
PIL_SRC := $(CORE_SRC) $(PIL_SIM_SRC) $(PIL_HOST_SRC) $(PIL_MCU_SRC) $(wildcard port/pil/*.c)
PIL_INC := $(CORE_INC) -Isim -Isim/generated -Iport/host -Iport/mcu -Iport/pil
PIL_DEFS := -DHOST_INPUT_SIZE=8192u -DFIN_BUILD_ID='"$(PIL_BUILD_ID)"'
PIL_HDRS := $(wildcard core/*.h core/generated/*.h port/*.h port/mcu/*.h port/host/*.h port/pil/*.h sim/*.h sim/generated/*.h)
PIL_LDFLAGS := $(MCU_ARCH) --specs=nano.specs --specs=nosys.specs -nostartfiles -Tport/mcu/stm32f405.ld \
               -Wl,--gc-sections -Wl,--defsym=_stack_size=0x2000
pil_obj = $(patsubst %.c,$(BUILD)/pil/$(1)/%.o,$(PIL_SRC))

.PHONY: pil
mcu: pil
pil: $(BUILD)/pil/fin-pil.elf $(BUILD)/pil/fin-pil-fault.elf
	@for f in $^; do $(MCU_SIZE) -A $$f | awk -v f=$$f '/^\.(isr_vector|text|ARM.exidx|data)/ {fl += $$2} \
	  /^\.(data|bss|_stack|_hstack)/ {r += $$2} END {printf "%s: flash %d bytes (%.1f KiB), RAM %d bytes (%.1f KiB)\n", \
	  f, fl, fl/1024, r, r/1024}'; done

$(BUILD)/pil/fin-pil.elf: $(call pil_obj,std) port/mcu/stm32f405.ld
	$(MCU_CC) $(PIL_LDFLAGS) -Wl,-Map=$(BUILD)/pil/fin-pil.map -o $@ $(call pil_obj,std) -lm

$(BUILD)/pil/fin-pil-fault.elf: $(call pil_obj,fault) port/mcu/stm32f405.ld
	$(MCU_CC) $(PIL_LDFLAGS) -o $@ $(call pil_obj,fault) -lm

$(BUILD)/pil/std/%.o: %.c $(PIL_HDRS)
	@mkdir -p $(dir $@)
	$(MCU_CC) $(MCU_CFLAGS) $(PIL_DEFS) $(PIL_INC) -c -o $@ $<

$(BUILD)/pil/fault/%.o: %.c $(PIL_HDRS)
	@mkdir -p $(dir $@)
	$(MCU_CC) $(MCU_CFLAGS) $(PIL_DEFS) -DFIN_PIL_FAULT_INJECTION $(PIL_INC) -c -o $@ $<
