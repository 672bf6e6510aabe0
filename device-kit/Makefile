# device-kit/Makefile — builds the gimbal-bench device kit:
#   make            build/libgimbal_link.a, the tests, build/reference-device and
#                   build/reference-device-broken (host compiler)
#   make test       builds and runs every test/*_test.c as build/<name>; fails if one fails
#   make test-float the same with -DGL_REAL_FLOAT (a single-precision unit) in build/float/
#   make arm        the library for Cortex-M4F linked into arm/stub_main.c in the float build
#                   (-DGL_REAL_FLOAT: the M4F's FPU is single precision): no heap or stdio
#                   referenced, flash <= 32 KiB and static RAM <= 16 KiB (arm-none-eabi-gcc);
#                   ARM_REAL=double builds the double kit (soft-float there) in build/arm-double
#   make clean
# Every src/*.c is part of the library (the numerics' files join by the wildcard).

CC ?= cc
ARM_CC ?= arm-none-eabi-gcc
ARM_NM ?= arm-none-eabi-nm
ARM_SIZE ?= arm-none-eabi-size

WARN := -Wall -Wextra -Werror -pedantic
CSTD := -std=c99
CFLAGS ?= -O2
HOST_FLAGS := $(CSTD) $(WARN) $(CFLAGS) -MMD -MP
INC := -Iinclude -Isrc

B := build
LIB := $(B)/libgimbal_link.a
LIB_SRC := $(sort $(wildcard src/*.c))
LIB_OBJ := $(LIB_SRC:src/%.c=$(B)/obj/%.o)
BROKEN_OBJ := $(LIB_SRC:src/%.c=$(B)/broken/%.o)

TEST_MAIN := $(sort $(wildcard test/*_test.c))
TEST_SUPPORT := $(filter-out $(TEST_MAIN),$(sort $(wildcard test/*.c)))
TEST_SUPPORT_OBJ := $(TEST_SUPPORT:test/%.c=$(B)/test/%.o)
TESTS := $(TEST_MAIN:test/%.c=$(B)/%)
GOLDEN := $(CURDIR)/test/golden/vectors.txt

# The reference device uses the numerics engineer's plant model when it is there, else a
# rigid body (examples/reference_device.c, GL_HAVE_PLANT).
PLANT_SRC := $(wildcard examples/plant.c)
REF_SRC := examples/reference_device.c $(PLANT_SRC)
REF_FLAGS := $(if $(PLANT_SRC),-DGL_HAVE_PLANT=1,) -D_POSIX_C_SOURCE=200809L -D_XOPEN_SOURCE=600

.PHONY: all test test-float arm clean
# Keep the objects of the pattern chains (make would delete them as intermediates).
.SECONDARY:
all: $(LIB) $(TESTS) $(B)/reference-device $(B)/reference-device-broken

$(B)/obj/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(HOST_FLAGS) $(INC) -c $< -o $@

$(B)/broken/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(HOST_FLAGS) $(INC) -DGL_BREAK_RULE=watchdog -c $< -o $@

$(LIB): $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(B)/libgimbal_link_broken.a: $(BROKEN_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(B)/test/%.o: test/%.c
	@mkdir -p $(dir $@)
	$(CC) $(HOST_FLAGS) $(INC) -Itest -DGL_GOLDEN_PATH='"$(GOLDEN)"' -c $< -o $@

$(B)/%_test: $(B)/test/%_test.o $(TEST_SUPPORT_OBJ) $(LIB)
	$(CC) $(CFLAGS) -o $@ $^ -lm

$(B)/ref/%.o: examples/%.c
	@mkdir -p $(dir $@)
	$(CC) $(HOST_FLAGS) $(INC) -Iexamples $(REF_FLAGS) -c $< -o $@

REF_OBJ := $(REF_SRC:examples/%.c=$(B)/ref/%.o)

$(B)/reference-device: $(REF_OBJ) $(LIB)
	$(CC) $(CFLAGS) -o $@ $^ -lm

# Breaks exactly one requirement (the watchdog trips after 500 ms instead of 250) so that a
# conformance suite can be shown to fail exactly that check.
$(B)/reference-device-broken: $(REF_OBJ) $(B)/libgimbal_link_broken.a
	$(CC) $(CFLAGS) -o $@ $^ -lm

# The end-to-end test runs the two reference devices over their pseudo-terminals.
test: $(TESTS) $(B)/reference-device $(B)/reference-device-broken
	@fail=0; for t in $(TESTS); do \
	    echo "== $$t"; \
	    if ./$$t; then :; else echo "FAILED: $$t"; fail=1; fi; \
	done; \
	if [ $$fail -ne 0 ]; then echo "make test: some tests failed"; exit 1; fi; \
	echo "make test: all $(words $(TESTS)) test programs passed"

# The whole suite on a single-precision kit (the golden vectors within the float build's
# documented tolerances); the host default stays double.
test-float:
	$(MAKE) B=$(B)/float CFLAGS="$(CFLAGS) -DGL_REAL_FLOAT" test

# ---- Cortex-M4F ------------------------------------------------------------------------------
# The float build by default: the M4F's FPU is single precision, double would be soft-float.
ARM_REAL ?= float
ifeq ($(ARM_REAL),float)
ARM_DIR := $(B)/arm
ARM_DEFS := -DGL_REAL_FLOAT
else
ARM_DIR := $(B)/arm-double
ARM_DEFS :=
endif
ARM_FLAGS := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os \
             -ffunction-sections -fdata-sections $(CSTD) $(WARN) $(ARM_DEFS) -DGL_NO_TEST_HOOKS
ARM_OBJ := $(LIB_SRC:src/%.c=$(ARM_DIR)/%.o)
ARM_ELF := $(ARM_DIR)/stub.elf
ARM_FLASH_MAX := 32768
ARM_RAM_MAX := 16384
# Anything of the heap or stdio in the kit's objects fails the build.
ARM_FORBIDDEN := malloc|calloc|realloc|free|_sbrk|_sbrk_r|printf|sprintf|snprintf|vprintf|vsprintf|vsnprintf|fprintf|vfprintf|puts|fputs|putchar|fputc|fopen|fclose|fread|fwrite|fflush|scanf|sscanf|fscanf|__assert_func

$(ARM_DIR)/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(ARM_CC) $(ARM_FLAGS) $(INC) -MMD -MP -c $< -o $@

$(ARM_DIR)/stub_main.o: arm/stub_main.c
	@mkdir -p $(dir $@)
	$(ARM_CC) $(ARM_FLAGS) $(INC) -MMD -MP -c $< -o $@

# Every global symbol the kit defines is kept (-u): the whole API, not only what the stub
# calls.
$(ARM_ELF): $(ARM_DIR)/stub_main.o $(ARM_OBJ)
	$(ARM_CC) $(ARM_FLAGS) --specs=nosys.specs --specs=nano.specs -nostartfiles -Wl,--gc-sections \
	    $$($(ARM_NM) -g --defined-only $(ARM_OBJ) | awk 'NF == 3 && $$2 ~ /[TRD]/ {printf " -Wl,-u,%s", $$3}') \
	    -Wl,-Map=$(ARM_DIR)/stub.map -o $@ $^ -lm

arm: $(ARM_ELF)
	@echo "make arm: the $(ARM_REAL) build$(if $(ARM_DEFS), ($(ARM_DEFS): the Cortex-M4F's FPU is single precision),) of the kit for Cortex-M4F"
	@bad=$$($(ARM_NM) -u $(ARM_OBJ) | awk '{print $$NF}' | grep -Ex '$(ARM_FORBIDDEN)' | sort -u); \
	if [ -n "$$bad" ]; then echo "make arm: the kit references $$bad"; exit 1; fi; \
	echo "make arm: no heap or stdio referenced by the kit's objects"
	@$(ARM_SIZE) $(ARM_ELF)
	@echo "make arm: where it goes (input sections kept by --gc-sections, from $(ARM_DIR)/stub.map;"
	@echo "          string literals are counted before the linker merges them):"
	@awk -f arm/footprint.awk $(ARM_DIR)/stub.map
	@set -- $$($(ARM_SIZE) $(ARM_ELF) | tail -n 1); \
	flash=$$(($$1 + $$2)); ram=$$(($$2 + $$3)); \
	echo "make arm: stub + kit + libc/libm linked ($(ARM_REAL) build): flash (text+data) $$flash bytes (limit $(ARM_FLASH_MAX)), static RAM (data+bss) $$ram bytes (limit $(ARM_RAM_MAX))"; \
	if [ $$flash -gt $(ARM_FLASH_MAX) ] || [ $$ram -gt $(ARM_RAM_MAX) ]; then \
	    echo "make arm: over the Cortex-M4F budget"; exit 1; fi

clean:
	rm -rf $(B)

-include $(wildcard $(B)/obj/*.d $(B)/broken/*.d $(B)/test/*.d $(B)/ref/*.d $(ARM_DIR)/*.d)
