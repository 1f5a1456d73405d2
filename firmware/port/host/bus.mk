# fin-bus: several simulated fin nodes on one CAN bus, served as an slcan adapter on a pty; included by firmware/Makefile.
BUS_SRC := $(wildcard port/host/bus/*.c) port/host/host_truth.c port/host/host_config.c
BUS_BUILD_ID ?= fin-bus-$(shell git rev-parse --short HEAD 2>/dev/null || echo dev)
BUS_DEFS := -DFIN_SIM_MATERIALS_DIR='"$(abspath sim/materials)"' -DFIN_BUILD_ID='"$(BUS_BUILD_ID)"'

host: $(BUILD)/fin-bus

$(BUILD)/fin-bus: $(BUS_SRC) $(CORE_SRC) $(SIM_SRC) $(wildcard port/host/bus/*.h port/host/host_truth.h port/host/host_config.h port/*.h core/*.h core/generated/*.h sim/*.h)
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS_COMMON) $(BUS_DEFS) $(CORE_INC) $(SIM_INC) -Iport/host -Iport/host/bus -o $@ $(BUS_SRC) $(CORE_SRC) $(SIM_SRC) -lm -lutil
