# Host port: fin-sim (real core + simulated plant on a pseudo-terminal); included by firmware/Makefile.
HOST_SRC := $(wildcard port/host/*.c)
HOST_BUILD_ID ?= fin-sim-$(shell git rev-parse --short HEAD 2>/dev/null || echo dev)
HOST_DEFS := -DFIN_SIM_MATERIALS_DIR='"$(abspath sim/materials)"' -DFIN_BUILD_ID='"$(HOST_BUILD_ID)"'

host: $(BUILD)/fin-sim

$(BUILD)/fin-sim: $(HOST_SRC) $(CORE_SRC) $(SIM_SRC) $(wildcard port/host/*.h port/*.h core/*.h core/generated/*.h sim/*.h)
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS_COMMON) $(HOST_DEFS) $(CORE_INC) $(SIM_INC) -Iport/host -o $@ $(HOST_SRC) $(CORE_SRC) $(SIM_SRC) -lm -lutil
