# fuzzygen: two commands set everything up.
#   make firmware   set up, regenerate the tables, build host / Cortex-M4F / Cortex-M0+ / ATmega2560,
#                   print the datasheet (sizes, cycles per step, table errors)
#   make test       set up, check the generated files are current, run the test suite (not the slow tests)
#   make test-slow  the same set-up, then the slow tests (CI runs the whole suite in one make test)
#   make arduino    the Arduino library folder build/arduino/FuzzygenOpenROV, its example built for the Mega 2560
#
# Setup: a virtualenv in .venv with fuzzygen installed editable; as root, the Debian cross
# toolchains are apt-installed when missing (otherwise the exact apt line is printed and the
# host build still runs).

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
FUZZYGEN := $(VENV)/bin/fuzzygen

CONTROLLER := firmware/controllers/openrov.yaml
GEN_DIR := firmware/generated
GEN := $(GEN_DIR)/openrov_tables.c $(GEN_DIR)/openrov_tables.h $(GEN_DIR)/openrov.json \
       $(GEN_DIR)/openrov_q15.c $(GEN_DIR)/openrov_q15.h $(GEN_DIR)/openrov_q15_avr.inc
BUILD := build

APT_PACKAGES := gcc-arm-none-eabi libnewlib-arm-none-eabi gcc-avr avr-libc binutils-avr simavr arduino-core-avr \
                clang libclang-rt-dev cppcheck
APT_TOOLS := arm-none-eabi-gcc avr-gcc simavr clang cppcheck
# the Arduino AVR core the Arduino library example is compiled against (tests/test_arduino.py)
APT_FILES := /usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h
# the libFuzzer runtime of clang (tests/test_fuzz.py; docs/targets.md)
APT_FILES += /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-*.a

CORE_SRC := firmware/src/fz_table.c firmware/src/fz_mesh.c firmware/src/fz_mixer.c firmware/src/fz_step.c
CORE_INC := $(wildcard firmware/include/*.h)
WARN := -std=c99 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wdouble-promotion \
        -Wfloat-equal -Wcast-align
INCS := -Ifirmware/include -I$(GEN_DIR)

HOST_CC ?= cc
HOST_CFLAGS := $(WARN) -O2
ARM_CC := arm-none-eabi-gcc
ARM_CFLAGS := $(WARN) -Os -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 \
              -ffunction-sections -fdata-sections
ARM_LDFLAGS := -Wl,--gc-sections -specs=nano.specs -specs=nosys.specs
AVR_CC := avr-gcc
# FZ_MESH_ORDER1_ONLY when no table is an order-2 mesh (one writes the mark below): leaving out the
# order-2 lookup code keeps the image inside 40 KB (fz_mesh.h)
AVR_CFLAGS := $(WARN) -Os -mmcu=atmega2560 -DF_CPU=16000000UL -ffunction-sections -fdata-sections \
              $$(grep -q 'build without FZ_MESH_ORDER1_ONLY' $(GEN_DIR)/openrov_tables.c || echo -DFZ_MESH_ORDER1_ONLY)
# the AVR step specialised to the generated configuration (its input and output scales as immediates)
AVR_CFLAGS += -DFZ_Q15_AVR_INC='"openrov_q15_avr.inc"'
AVR_LDFLAGS := -Wl,--gc-sections
AVR_SRC := firmware/src/fz_mesh_avr.S firmware/src/fz_table_avr.S firmware/src/fz_step_q15_avr.S

.PHONY: firmware test test-slow setup toolchains generate check-generated verify gate host cortex-m4f cortex-m0plus atmega2560 datasheet arduino clean

firmware: setup generate verify host cortex-m4f cortex-m0plus atmega2560 datasheet

# make test: every test but the `slow` ones (long equivalence sweeps, the README walk-through);
# make test-slow: only those (CI, .ci/run, runs both in one make test). On every core: pytest-xdist, tests grouped
# and ordered by tests/conftest.py (longest first, one worker per costly module fixture).
# PYTEST_ARGS: extra pytest arguments, e.g. PYTEST_ARGS="-k sizing".
PYTEST_ARGS ?=
PYTEST_XDIST := -n auto --dist loadgroup --no-loadscope-reorder
test: setup
	@$(MAKE) --no-print-directory -j2 $(GATE_AND_BUILDS)
	$(PY) -m pytest -q $(PYTEST_XDIST) -m "not slow" $(PYTEST_ARGS)

test-slow: setup
	@$(MAKE) --no-print-directory -j2 $(GATE_AND_BUILDS)
	$(PY) -m pytest -q $(PYTEST_XDIST) -m slow $(PYTEST_ARGS)

# the generated files' two gates side by side (one core each): current, and every claim holds;
# before the tests, the images are built on the core the shorter gate leaves free
gate: $(VENV)/.installed
	$(MAKE) --no-print-directory -j2 check-generated verify
GATE_AND_BUILDS := check-generated verify host cortex-m4f cortex-m0plus atmega2560

# --- setup -----------------------------------------------------------------------------------

setup: $(VENV)/.installed toolchains

$(VENV)/.installed: pyproject.toml constraints.txt setup.py
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@# --no-compile: bytecode is written on first import, for the modules used only (faster set-up)
	$(PY) -m pip install -q --no-compile --disable-pip-version-check -c constraints.txt -e '.[test]'
	@touch $@

toolchains:
	@missing=""; for t in $(APT_TOOLS); do command -v $$t >/dev/null || missing="$$missing $$t"; done; \
	for f in $(APT_FILES); do test -e $$f || missing="$$missing $$f"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing cross toolchains ($$missing missing)"; \
	    export DEBIAN_FRONTEND=noninteractive; \
	    apt-get update -qq && apt-get install -y -qq --no-install-recommends $(APT_PACKAGES) >/dev/null; \
	  else \
	    echo "note: missing$$missing; install with: sudo apt-get install $(APT_PACKAGES)"; \
	  fi; \
	fi

# --- generated tables ------------------------------------------------------------------------

generate: $(VENV)/.installed
	$(FUZZYGEN) generate $(CONTROLLER) -o $(GEN_DIR)

check-generated: $(VENV)/.installed
	$(FUZZYGEN) generate $(CONTROLLER) -o $(GEN_DIR) --check -q

# every error claim of the generated files re-checked against the reference (exit 1 if exceeded)
verify: $(VENV)/.installed
	$(FUZZYGEN) verify $(CONTROLLER) $(GEN_DIR) -q

# --- builds ----------------------------------------------------------------------------------

host: $(BUILD)/host/libfz.a $(BUILD)/host/fz_demo

$(BUILD)/host/%.o: firmware/src/%.c $(CORE_INC) $(GEN)
	@mkdir -p $(@D)
	$(HOST_CC) $(HOST_CFLAGS) $(INCS) -c $< -o $@

$(BUILD)/host/openrov_tables.o: $(GEN_DIR)/openrov_tables.c $(CORE_INC) $(GEN)
	@mkdir -p $(@D)
	$(HOST_CC) $(HOST_CFLAGS) $(INCS) -c $< -o $@

$(BUILD)/host/libfz.a: $(BUILD)/host/fz_table.o $(BUILD)/host/fz_mesh.o $(BUILD)/host/fz_mixer.o $(BUILD)/host/fz_step.o \
                       $(BUILD)/host/openrov_tables.o
	ar rcs $@ $^

$(BUILD)/host/fz_demo: firmware/host/fz_demo.c $(BUILD)/host/libfz.a
	$(HOST_CC) $(HOST_CFLAGS) $(INCS) $< $(BUILD)/host/libfz.a -o $@

# The images of `make firmware` (firmware/targets/fz_target_main.c): every MCU runs the integer
# step fz_step_q15() on Q15 tables -- on the Cortex-M4F too, where it takes fewer instructions than
# the float step (the datasheet below measures both and says which one is shipped).
Q15_SRC := $(CORE_SRC) firmware/src/fz_step_q15.c $(GEN_DIR)/openrov_tables.c $(GEN_DIR)/openrov_q15.c \
           firmware/targets/fz_target_main.c
# FZ_Q15_MESH_ONLY when every Q15 table is a mesh (a uniform one writes the mark below): the
# uniform-grid lookups are left out of the images (fz_table.c); FZ_MESH_FAST_ONLY when every Q15
# mesh has the fast flag: the portable-C mesh lookup is left out of the AVR image (fz_mesh.c).
# fuzzygen.targets.build and the Arduino library (fz_options.h) do the same.
Q15_DEF := -DFZ_TABLE_FORMAT=FZ_FORMAT_Q15 \
           $$(grep -q 'build without FZ_Q15_MESH_ONLY' $(GEN_DIR)/openrov_tables.c || echo -DFZ_Q15_MESH_ONLY) \
           $$(grep -q 'build without FZ_MESH_FAST_ONLY' $(GEN_DIR)/openrov_tables.c || echo -DFZ_MESH_FAST_ONLY)
ARM_M0P_CFLAGS := $(WARN) -Os -mcpu=cortex-m0plus -mthumb -mfloat-abi=soft -ffunction-sections -fdata-sections

cortex-m4f: $(GEN)
	@if command -v $(ARM_CC) >/dev/null; then \
	  mkdir -p $(BUILD)/cortex-m4f && \
	  $(ARM_CC) $(ARM_CFLAGS) $(Q15_DEF) $(INCS) $(Q15_SRC) $(ARM_LDFLAGS) -o $(BUILD)/cortex-m4f/fz_openrov.elf; \
	else echo "skipping Cortex-M4F build: $(ARM_CC) not installed"; fi

cortex-m0plus: $(GEN)
	@if command -v $(ARM_CC) >/dev/null; then \
	  mkdir -p $(BUILD)/cortex-m0plus && \
	  $(ARM_CC) $(ARM_M0P_CFLAGS) $(Q15_DEF) $(INCS) $(Q15_SRC) $(ARM_LDFLAGS) -o $(BUILD)/cortex-m0plus/fz_openrov.elf; \
	else echo "skipping Cortex-M0+ build: $(ARM_CC) not installed"; fi

atmega2560: $(GEN)
	@if command -v $(AVR_CC) >/dev/null; then \
	  mkdir -p $(BUILD)/atmega2560 && \
	  $(AVR_CC) $(AVR_CFLAGS) $(Q15_DEF) $(INCS) $(Q15_SRC) $(AVR_SRC) $(AVR_LDFLAGS) -o $(BUILD)/atmega2560/fz_openrov.elf; \
	else echo "skipping ATmega2560 build: $(AVR_CC) not installed"; fi

# --- Arduino library (generated into build/, not committed) ------------------------------------

ARDUINO_NAME := FuzzygenOpenROV
ARDUINO_LIB := $(BUILD)/arduino/$(ARDUINO_NAME)

arduino: setup check-generated
	$(PY) -m fuzzygen.arduino $(CONTROLLER) -o $(ARDUINO_LIB) --name $(ARDUINO_NAME) \
	  --build $(BUILD)/arduino/build

# the datasheet of what was built: flash / RAM per image, cycles and instructions per control step
# (simavr, Unicorn), and per surface its scheme, bytes and bounded error. It exits 3 when a goal
# it prints is not met ("goals not met: ..." at its end): the images are built and usable, so
# make firmware goes on; any other failure stops it.
datasheet: host cortex-m4f cortex-m0plus atmega2560
	@$(PY) -m fuzzygen.datasheet $(CONTROLLER) --build $(BUILD); rc=$$?; [ $$rc -eq 0 ] || [ $$rc -eq 3 ]

clean:
	rm -rf $(BUILD)
