# C unit tests (cmocka, one binary per tests/test_*.c, under ASan/UBSan) and the libFuzzer harnesses.
# Included by firmware/Makefile; paths are relative to firmware/. New core modules and new test_*.c files are
# picked up by the wildcards, nothing to edit. tests/test_sim_*.c also link $(SIM_SRC) (from sim/sim.mk).
TEST_BUILD := $(BUILD)/tests
TEST_SAN := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
TEST_CFLAGS := $(CFLAGS_COMMON) -O1 $(TEST_SAN)
# Core objects see only core/ and port/ (rule 1 of DESIGN.md); sim objects add $(SIM_INC); test code sees all.
TEST_INC := $(CORE_INC) $(SIM_INC) -Itests -Itests/generated
test_obj_inc = $(CORE_INC) $(if $(filter sim/%,$(1)),$(SIM_INC)) $(if $(filter tests/%,$(1)),-Itests -Itests/generated)
TEST_LIBS := -lcmocka -lcjson -lm
FIN_VECTORS_DIR ?= $(abspath ../protocol/vectors)
export FIN_VECTORS_DIR

TEST_SRCS := $(sort $(wildcard tests/test_*.c))
TEST_BINS := $(patsubst tests/%.c,$(TEST_BUILD)/%,$(TEST_SRCS))
TEST_HELPER_SRC := $(wildcard tests/generated/*.c)
test_obj = $(patsubst %.c,$(TEST_BUILD)/obj/%.o,$(1))
TEST_CORE_OBJ := $(call test_obj,$(CORE_SRC) $(TEST_HELPER_SRC))
TEST_SIM_OBJ := $(call test_obj,$(SIM_SRC))

# Keep the objects (make would delete them as intermediates of the pattern rules below).
.SECONDARY: $(TEST_CORE_OBJ) $(TEST_SIM_OBJ)

# Core (+ generated JSON helper) and sim objects go into archives, so a test links only the modules it uses.
$(TEST_BUILD)/libcore.a: $(TEST_CORE_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

$(TEST_BUILD)/libsim.a: $(TEST_SIM_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

$(TEST_BUILD)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(TEST_CFLAGS) $(call test_obj_inc,$<) -MMD -MP -c $< -o $@

# The shortest stem wins, so test_sim_* takes this rule and every other test the next one.
$(TEST_BUILD)/test_sim_%: tests/test_sim_%.c $(TEST_BUILD)/libsim.a $(TEST_BUILD)/libcore.a
	@mkdir -p $(dir $@)
	$(CC) $(TEST_CFLAGS) $(TEST_INC) -MMD -MP $(filter %.c %.a,$^) $(TEST_LIBS) -o $@

$(TEST_BUILD)/test_%: tests/test_%.c $(TEST_BUILD)/libcore.a
	@mkdir -p $(dir $@)
	$(CC) $(TEST_CFLAGS) $(TEST_INC) -MMD -MP $(filter %.c %.a,$^) $(TEST_LIBS) -o $@

-include $(wildcard $(TEST_BUILD)/*.d $(TEST_BUILD)/obj/*/*.d $(TEST_BUILD)/obj/*/*/*.d)

# Runs every test binary (all of them, even after a failure) and fails if any failed.
test: $(TEST_BINS)
	@failed=""; \
	for t in $(TEST_BINS); do \
	    echo "== $$t"; \
	    $$t || failed="$$failed $$t"; \
	done; \
	if [ -n "$$failed" ]; then echo "C tests FAILED:$$failed"; exit 1; fi; \
	echo "C tests passed: $(words $(TEST_BINS)) binaries (vectors from $(FIN_VECTORS_DIR))"

# ---------------------------------------------------------------------------------------------------------------
# Fuzzing: libFuzzer + ASan/UBSan via clang-14, seeded from the shared vectors. Only the framing and the generated
# codec are linked, so the harnesses do not depend on the rest of core.
FUZZ_CC ?= clang-14
FUZZ_SECONDS ?= 20
FUZZ_REQUIRED ?= 0
FUZZ_BUILD := $(BUILD)/fuzz
FUZZ_FLAGS := $(CSTD) $(WARN) -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all $(CORE_INC)
FUZZ_LIB_SRC := core/fin_frame.c core/generated/fin_messages.c
FUZZ_TARGETS := fuzz_frame_decoder fuzz_msg_decode fuzz_device_cmd
# The command handler's harness links the whole core (fin_device fed arbitrary frames through a fake port).
$(FUZZ_BUILD)/fuzz_device_cmd: tests/fuzz/fuzz_device_cmd.c $(CORE_SRC)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(filter %.c,$^) -lm -o $@


$(FUZZ_BUILD)/vectors_to_corpus: tests/fuzz/vectors_to_corpus.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_COMMON) $< -lcjson -o $@

$(FUZZ_BUILD)/fuzz_%: tests/fuzz/fuzz_%.c $(FUZZ_LIB_SRC) core/fin_frame.h core/generated/fin_messages.h
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(filter %.c,$^) -o $@

FUZZ_PROBE := echo 'int LLVMFuzzerTestOneInput(const unsigned char *d, unsigned long n) { (void)d; (void)n; return 0; }' | \
    $(FUZZ_CC) -x c -fsanitize=fuzzer - -o /dev/null >/dev/null 2>&1

# Each harness runs FUZZ_SECONDS; a crash leaves its input in $(FUZZ_BUILD)/ and fails the target.
.PHONY: fuzz-run
fuzz:
	@if command -v $(FUZZ_CC) >/dev/null 2>&1 && $(FUZZ_PROBE); then \
	    $(MAKE) --no-print-directory fuzz-run; \
	else \
	    echo "fuzz: $(FUZZ_CC) with libFuzzer is not available: install clang-14 libclang-rt-14-dev"; \
	    if [ "$(FUZZ_REQUIRED)" = "1" ]; then exit 1; fi; \
	    echo "fuzz: skipped (set FUZZ_REQUIRED=1 to make this an error)"; \
	fi

fuzz-run: $(addprefix $(FUZZ_BUILD)/,$(FUZZ_TARGETS)) $(FUZZ_BUILD)/vectors_to_corpus
	rm -rf $(FUZZ_BUILD)/seed && mkdir -p $(FUZZ_BUILD)/seed/frame $(FUZZ_BUILD)/seed/msg
	$(FUZZ_BUILD)/vectors_to_corpus $(FIN_VECTORS_DIR) $(FUZZ_BUILD)/seed/frame $(FUZZ_BUILD)/seed/msg
	@for h in $(FUZZ_TARGETS); do \
	    kind=$${h#fuzz_}; kind=$${kind%%_*}; [ "$$kind" = device ] && kind=frame; \
	    mkdir -p $(FUZZ_BUILD)/corpus/$$h; \
	    echo "== $$h for $(FUZZ_SECONDS) s (log: $(FUZZ_BUILD)/$$h.log)"; \
	    ( cd $(FUZZ_BUILD) && ./$$h -max_total_time=$(FUZZ_SECONDS) -max_len=4200 -print_final_stats=1 \
	        -artifact_prefix=./$$h- corpus/$$h seed/$$kind ) >$(FUZZ_BUILD)/$$h.log 2>&1; rc=$$?; \
	    grep -E '^stat::|INITED|DONE|ERROR|SUMMARY|Test unit written' $(FUZZ_BUILD)/$$h.log; \
	    [ $$rc -eq 0 ] || { echo "fuzz: $$h FAILED (rc $$rc, input saved under $(FUZZ_BUILD)/)"; exit 1; }; \
	done; echo "fuzz: all harnesses ran $(FUZZ_SECONDS) s each without a finding"
