# Simulated plant (host build; port/pil/pil.mk builds it for the Cortex-M too) and the calibration harness fin-calib; included by firmware/Makefile.
SIM_SRC := sim/fin_plant.c sim/fin_hydro.c sim/fin_servo.c sim/fin_sensors.c sim/fin_rng.c sim/fin_params.c
SIM_SRC += sim/fin_fixture.c sim/fin_adc_check.c
SIM_INC := -Isim
# fin-calib runs the device's controller with fin-sim's device configuration (port/host/host_config.c).
CALIB_SRC := sim/fin_calib_main.c sim/fin_calib_gait.c port/host/host_config.c $(CORE_SRC)
CALIB_MATERIAL ?= sim/materials/pdms-1-10.toml
CALIB_SEED ?= 1
CALIB_OUT ?= $(BUILD)/calibration

.PHONY: calib fidelity
PYTHON ?= python3
host: $(BUILD)/fin-calib

$(BUILD)/fin-calib: $(CALIB_SRC) $(SIM_SRC) $(wildcard sim/*.h core/*.h core/generated/*.h port/*.h port/host/host_config.h)
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS_COMMON) $(CORE_INC) $(SIM_INC) -Iport/host -o $@ $(CALIB_SRC) $(SIM_SRC) -lm

# Runs all three materials, forward and backward twins, into $(CALIB_OUT)/<material>.csv.
calib: $(BUILD)/fin-calib
	@mkdir -p $(CALIB_OUT)
	for m in rigid pdms-1-10 pdms-1-20; do \
	  $(BUILD)/fin-calib --material sim/materials/$$m.toml --seed $(CALIB_SEED) --backward -o $(CALIB_OUT)/$$m.csv || exit 1; \
	done

# Regenerates the fidelity table (claims, paper, finbench, status) in sim/README.md from a fresh fin-calib run.
fidelity: $(BUILD)/fin-calib
	$(PYTHON) sim/calibration/fidelity.py
