# fuzzygen: two commands set everything up.
#   make firmware   set up, regenerate the tables, build host / Cortex-M4F / ATmega2560, print sizes
#   make test       set up, check the generated files are current, run the test suite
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
       $(GEN_DIR)/openrov_q15.c $(GEN_DIR)/openrov_q15.h
BUILD := build

APT_PACKAGES := gcc-arm-none-eabi libnewlib-arm-none-eabi gcc-avr avr-libc binutils-avr simavr arduino-core-avr \
                clang libclang-rt-dev cppcheck
APT_TOOLS := arm-none-eabi-gcc avr-gcc simavr clang cppcheck
# the Arduino AVR core the Arduino library example is compiled against (tests/test_arduino.py)
APT_FILES := /usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h
# the libFuzzer runtime of clang (tests/test_fuzz.py; docs/targets.md)
APT_FILES += /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-*.a

CORE_SRC := firmware/src/fz_table.c firmware/src/fz_mixer.c firmware/src/fz_step.c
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
AVR_CFLAGS := $(WARN) -Os -mmcu=atmega2560 -DF_CPU=16000000UL -ffunction-sections -fdata-sections
AVR_LDFLAGS := -Wl,--gc-sections

.PHONY: firmware test setup toolchains generate check-generated host cortex-m4f atmega2560 sizes arduino clean

firmware: setup generate host cortex-m4f atmega2560 sizes

# PYTEST_ARGS: e.g. make test PYTEST_ARGS="-m 'not slow'" for a quicker local run (CI runs everything)
PYTEST_ARGS ?=
test: setup check-generated host cortex-m4f atmega2560
	$(PY) -m pytest -q -n auto $(PYTEST_ARGS)

# --- setup -----------------------------------------------------------------------------------

setup: $(VENV)/.installed toolchains

$(VENV)/.installed: pyproject.toml constraints.txt setup.py
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -c constraints.txt -e '.[test]'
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

# --- builds ----------------------------------------------------------------------------------

host: $(BUILD)/host/libfz.a $(BUILD)/host/fz_demo

$(BUILD)/host/%.o: firmware/src/%.c $(CORE_INC) $(GEN)
	@mkdir -p $(@D)
	$(HOST_CC) $(HOST_CFLAGS) $(INCS) -c $< -o $@

$(BUILD)/host/openrov_tables.o: $(GEN_DIR)/openrov_tables.c $(CORE_INC) $(GEN)
	@mkdir -p $(@D)
	$(HOST_CC) $(HOST_CFLAGS) $(INCS) -c $< -o $@

$(BUILD)/host/libfz.a: $(BUILD)/host/fz_table.o $(BUILD)/host/fz_mixer.o $(BUILD)/host/fz_step.o \
                       $(BUILD)/host/openrov_tables.o
	ar rcs $@ $^

$(BUILD)/host/fz_demo: firmware/host/fz_demo.c $(BUILD)/host/libfz.a
	$(HOST_CC) $(HOST_CFLAGS) $(INCS) $< $(BUILD)/host/libfz.a -o $@

cortex-m4f: $(GEN)
	@if command -v $(ARM_CC) >/dev/null; then \
	  mkdir -p $(BUILD)/cortex-m4f && \
	  $(ARM_CC) $(ARM_CFLAGS) $(INCS) $(CORE_SRC) $(GEN_DIR)/openrov_tables.c firmware/targets/fz_target_main.c \
	    $(ARM_LDFLAGS) -o $(BUILD)/cortex-m4f/fz_openrov.elf; \
	else echo "skipping Cortex-M4F build: $(ARM_CC) not installed"; fi

atmega2560: $(GEN)
	@if command -v $(AVR_CC) >/dev/null; then \
	  mkdir -p $(BUILD)/atmega2560 && \
	  $(AVR_CC) $(AVR_CFLAGS) $(INCS) $(CORE_SRC) $(GEN_DIR)/openrov_tables.c firmware/targets/fz_target_main.c \
	    $(AVR_LDFLAGS) -o $(BUILD)/atmega2560/fz_openrov.elf; \
	else echo "skipping ATmega2560 build: $(AVR_CC) not installed"; fi

# --- Arduino library (generated into build/, not committed) ------------------------------------

ARDUINO_NAME := FuzzygenOpenROV
ARDUINO_LIB := $(BUILD)/arduino/$(ARDUINO_NAME)

arduino: setup check-generated
	$(PY) -m fuzzygen.arduino $(CONTROLLER) -o $(ARDUINO_LIB) --name $(ARDUINO_NAME) \
	  --build $(BUILD)/arduino/build

sizes: host
	@$(PY) -m fuzzygen.sizes $(BUILD)

clean:
	rm -rf $(BUILD)
