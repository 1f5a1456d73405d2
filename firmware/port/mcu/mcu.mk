# Cortex-M4F build (STM32F405): the portable core + port/mcu, arm-none-eabi-gcc with newlib nano; included by
# firmware/Makefile. `make -C firmware mcu` builds $(BUILD)/mcu/fin-mcu.elf and prints flash and RAM use.
MCU_CC ?= arm-none-eabi-gcc
MCU_SIZE ?= arm-none-eabi-size
MCU_ARCH := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
MCU_CFLAGS := $(CSTD) $(WARN) -Os -g -ffunction-sections -fdata-sections $(MCU_ARCH)
MCU_LDFLAGS := $(MCU_ARCH) --specs=nano.specs --specs=nosys.specs -nostartfiles -Tport/mcu/stm32f405.ld \
               -Wl,--gc-sections -Wl,-Map=$(BUILD)/mcu/fin-mcu.map
MCU_SRC := $(CORE_SRC) $(wildcard port/mcu/*.c)
MCU_BUILD_ID ?= fin-mcu-$(shell git rev-parse --short HEAD 2>/dev/null || echo dev)
MCU_OBJ := $(patsubst %.c,$(BUILD)/mcu/obj/%.o,$(MCU_SRC))

mcu: $(BUILD)/mcu/fin-mcu.elf
	@$(MCU_SIZE) $<
	@$(MCU_SIZE) -A $< | awk '/^\.(isr_vector|text|ARM.exidx|data)/ {f += $$2} /^\.(data|bss|_stack|_hstack)/ {r += $$2} \
	  END {printf "flash %d bytes (%.1f KiB of 1024), RAM %d bytes (%.1f KiB of 128, incl. 8 + 2 KiB stacks)\n", f, f/1024, r, r/1024}'

$(BUILD)/mcu/fin-mcu.elf: $(MCU_OBJ) port/mcu/stm32f405.ld
	$(MCU_CC) $(MCU_LDFLAGS) -o $@ $(MCU_OBJ) -lm

$(BUILD)/mcu/obj/%.o: %.c $(wildcard core/*.h core/generated/*.h port/*.h port/mcu/*.h)
	@mkdir -p $(dir $@)
	$(MCU_CC) $(MCU_CFLAGS) $(if $(filter port/mcu/mcu_main.c,$<),-DFIN_BUILD_ID='"$(MCU_BUILD_ID)"') $(CORE_INC) -Iport/mcu -c -o $@ $<
