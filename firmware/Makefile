# RD-PWM12 firmware: ATmega328P, 12 hobby servos behind Dynamixel Protocol 2.0.
#   make                  the AVR ELF + HEX (build/rdpwm12.elf), the simavr harness, host tests
#   make test             host unit tests (+ golden vectors) + fuzz smoke + simavr end to end
#   make fuzz             the long libFuzzer run (FUZZ_RUNS executions, FUZZ_JOBS processes)
#   make fuzz-smoke       about FUZZ_SMOKE_S seconds of fuzzing from the seeds
#   make flash PORT=/dev/ttyACM0   avrdude, Arduino (optiboot) bootloader at 115200
#   make arduino          the Arduino IDE sketch folder build/arduino/rdpwm12/ (from the sources)
#   make release          refresh release/rdpwm12.hex and release/rdpwm12-arduino.zip (the sketch folder)
#   make size             flash and RAM use
#   make budget           fails if flash or static RAM is over its budget
#   make stack            the worst-case stack depth, from the disassembly (tools/avr_stack.py)
#   make clean
# Tools: avr-gcc/avr-libc, gcc, clang (libFuzzer), libsimavr-dev + libelf, avrdude, python3 with
# pytest and dynamixel_sdk for the end-to-end tests (PYTEST; PYTEST_E2E=0 skips them).

BUILD    ?= build
AVR_CC   ?= avr-gcc
OBJCOPY  ?= avr-objcopy
AVR_SIZE ?= avr-size
AVRDUDE  ?= avrdude
CC       ?= gcc
CLANG    ?= clang
MCU      ?= atmega328p
F_CPU    ?= 16000000UL
PYTHON   ?= $(firstword $(abspath $(wildcard ../.venv/bin/python)) python3)
PYTEST   ?= $(PYTHON) -m pytest
PYTEST_E2E ?= 1
GOLDEN   ?= ../tests/golden/protocol2.vectors
LOCAL_VECTORS := $(wildcard tests/vectors_local.txt)
FUZZ_RUNS    ?= 10000000
FUZZ_JOBS    ?= 2
FUZZ_SMOKE_S ?= 20
PORT     ?=
PROGRAMMER ?= arduino
UPLOAD_BAUD ?= 115200

CORE_SRC := $(wildcard core/*.c)
CORE_HDR := $(wildcard core/*.h)
HAL_SRC  := $(wildcard hal/avr/*.c)
HAL_HDR  := $(wildcard hal/avr/*.h)
TEST_SRC := $(wildcard tests/*.c)
TEST_HDR := $(wildcard tests/*.h)

# Every instruction is in the default build (BULK_WRITE, FAST_BULK_READ and CLEAR too: the SDK's
# examples use them) with the field-by-field check of a loaded EEPROM image. Budgets, checked by
# `make budget` (part of `make test`): flash <= FLASH_BUDGET (31 KB of the 32 KB, the rest is
# Optiboot's 0.5 KB and slack), static RAM (.data + .bss) <= RAM_BUDGET of the 2,048 B; the stack
# peak is measured in simavr by tests/firmware/test_budgets.py, and bounded by `make stack`: the
# deepest call path from main plus the interrupts that can land on it (>= 128 B must stay free).
# The recursions the bound allows, each as deep as the source makes it: Indirect Data k reads the
# field its Indirect Address names, a direct one (dxl_table.c refuses others), so one indirect
# read recurses once. An indirect write does not recurse (indirect_runs writes direct fields).
STACK_UNROLL := --unroll field_get_i=2 --unroll dxl_reader_next=2
STACK_ARGS ?=
AVR_OPTS ?=
FLASH_BUDGET ?= 31744
RAM_BUDGET ?= 1750
AVR_FLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=c99 -Wall -Wextra -Werror \
	-ffunction-sections -fdata-sections -Icore -Ihal/avr -DDXL_PLATFORM_HEADER=\"dxl_platform.h\" \
	-flto -mrelax -mcall-prologues -mstrict-X -Wl,--gc-sections $(AVR_OPTS)
HOST_FLAGS := -std=c99 -Wall -Wextra -Werror -g -O1 -fsanitize=address,undefined \
	-fno-sanitize-recover=undefined -Icore -Itests
FUZZ_FLAGS := -std=c99 -Wall -Wextra -Werror -g -O1 -fsanitize=fuzzer,address,undefined \
	-fno-sanitize-recover=undefined -Icore
FUZZ_ARGS := -max_len=1024 -timeout=10 -print_final_stats=1

ELF     := $(BUILD)/rdpwm12.elf
HEX     := $(BUILD)/rdpwm12.hex
CYCLES  := $(BUILD)/cycles.elf
RDSIM   := $(BUILD)/rdsim
TESTS   := $(BUILD)/test_core
TESTS_N := $(BUILD)/test_core_nibble
FUZZER  := $(BUILD)/fuzz_dxl

.PHONY: all test unit budget stack release arduino release-check fuzz fuzz-smoke fuzz-regressions e2e flash size clean

all: $(ELF) $(HEX) $(CYCLES) $(RDSIM) $(TESTS)

$(BUILD):
	mkdir -p $@

$(ELF): $(CORE_SRC) $(CORE_HDR) $(HAL_SRC) $(HAL_HDR) Makefile | $(BUILD)
	$(AVR_CC) $(AVR_FLAGS) -o $@ $(CORE_SRC) $(HAL_SRC)

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

# Cycle micro-benchmarks of the core on the AVR (bench/bench_firmware.py runs them in rdsim).
$(CYCLES): sim/cycles.c $(CORE_SRC) $(CORE_HDR) Makefile | $(BUILD)
	$(AVR_CC) $(AVR_FLAGS) -o $@ sim/cycles.c $(CORE_SRC)

$(RDSIM): sim/rdsim.c | $(BUILD)
	$(CC) -std=c99 -O2 -Wall -Wextra -Werror -I/usr/include/simavr -o $@ $< -lsimavr -lelf -lpthread -lutil

$(TESTS): $(CORE_SRC) $(CORE_HDR) $(TEST_SRC) $(TEST_HDR) | $(BUILD)
	$(CC) $(HOST_FLAGS) -o $@ $(CORE_SRC) $(TEST_SRC)

# The same tests with the 16-entry CRC table (DXL_CRC_NIBBLE, for a tighter flash budget).
$(TESTS_N): $(CORE_SRC) $(CORE_HDR) $(TEST_SRC) $(TEST_HDR) | $(BUILD)
	$(CC) $(HOST_FLAGS) -DDXL_CRC_NIBBLE -o $@ $(CORE_SRC) $(TEST_SRC)

$(FUZZER): fuzz/fuzz_dxl.c $(CORE_SRC) $(CORE_HDR) | $(BUILD)
	$(CLANG) $(FUZZ_FLAGS) -o $@ fuzz/fuzz_dxl.c $(CORE_SRC)

test: unit budget release-check fuzz-smoke e2e

unit: $(TESTS) $(TESTS_N)
	./$(TESTS) $(GOLDEN) $(LOCAL_VECTORS)
	./$(TESTS_N) $(GOLDEN) $(LOCAL_VECTORS)

budget: $(ELF)
	@set -- $$($(AVR_SIZE) $(ELF) | awk 'NR == 2 {print $$1 + $$2, $$2 + $$3}'); \
	echo "flash $$1 B (budget $(FLASH_BUDGET)), static RAM $$2 B (budget $(RAM_BUDGET))"; \
	test $$1 -le $(FLASH_BUDGET) && test $$2 -le $(RAM_BUDGET) || { echo "over budget"; exit 1; }

stack: $(ELF)
	@$(PYTHON) tools/avr_stack.py $(ELF) $(STACK_UNROLL) $(STACK_ARGS)

# Every saved finding replays cleanly, then a short run from the seeds (a scratch corpus: the
# committed seeds stay as they are).
fuzz-regressions: $(FUZZER)
	@./$(FUZZER) $(FUZZ_ARGS) fuzz/regressions/* fuzz/seeds/* > $(BUILD)/fuzz-regressions.log 2>&1; rc=$$?; \
	grep -a 'fuzz_dxl:\|SUMMARY' $(BUILD)/fuzz-regressions.log; \
	echo "fuzz regressions and seeds replayed: rc=$$rc"; exit $$rc

fuzz-smoke: $(FUZZER) fuzz-regressions
	@rm -rf $(BUILD)/corpus-smoke && mkdir -p $(BUILD)/corpus-smoke
	@./$(FUZZER) $(FUZZ_ARGS) -max_total_time=$(FUZZ_SMOKE_S) -artifact_prefix=$(BUILD)/ \
		$(BUILD)/corpus-smoke fuzz/seeds > $(BUILD)/fuzz-smoke.log 2>&1; rc=$$?; \
	grep -a '^stat::number_of_executed_units\|^stat::average_exec_per_sec\|fuzz_dxl:\|SUMMARY\|Test unit' $(BUILD)/fuzz-smoke.log; \
	echo "fuzz smoke: $(FUZZ_SMOKE_S) s, rc=$$rc (log: $(BUILD)/fuzz-smoke.log)"; exit $$rc

# The long run: FUZZ_RUNS executions in all, split over FUZZ_JOBS processes; the corpus grows in
# build/corpus, findings land in build/ (copy them to fuzz/regressions/ once fixed), the log of
# each job in build/fuzz-N.log and a summary in build/fuzz-summary.txt.
fuzz: $(FUZZER) fuzz-regressions
	mkdir -p $(BUILD)/corpus
	rm -f $(BUILD)/fuzz-*.log
	start=$$(date +%s); \
	for j in $$(seq 1 $(FUZZ_JOBS)); do \
		./$(FUZZER) $(FUZZ_ARGS) -runs=$$(( $(FUZZ_RUNS) / $(FUZZ_JOBS) )) -seed=$$j \
			-artifact_prefix=$(BUILD)/ $(BUILD)/corpus fuzz/seeds > $(BUILD)/fuzz-$$j.log 2>&1 & \
	done; \
	wait; \
	end=$$(date +%s); \
	runs=$$(cat $(BUILD)/fuzz-*.log | awk '/^stat::number_of_executed_units:/ {n += $$2} END {print n + 0}'); \
	rate=$$(cat $(BUILD)/fuzz-*.log | awk '/^stat::average_exec_per_sec:/ {n += $$2} END {print n + 0}'); \
	finds=$$(ls $(BUILD)/crash-* $(BUILD)/leak-* $(BUILD)/timeout-* $(BUILD)/oom-* 2>/dev/null | wc -l); \
	corpus=$$(ls $(BUILD)/corpus | wc -l); \
	echo "executions=$$runs exec_per_s=$$rate seconds=$$((end - start)) jobs=$(FUZZ_JOBS) findings=$$finds corpus=$$corpus" \
		| tee $(BUILD)/fuzz-summary.txt; \
	test $$finds = 0

e2e: $(ELF) $(RDSIM)
ifeq ($(PYTEST_E2E),1)
	cd .. && $(PYTEST) -q -p no:cacheprovider tests/firmware
else
	@echo "simavr end-to-end tests skipped (PYTEST_E2E=$(PYTEST_E2E))"
endif

# Through the Arduino bootloader: -D (no chip erase: the bootloader stays). With an ISP programmer
# (PROGRAMMER=usbasp, ...) the chip is erased first, bootloader and all (the firmware needs none).
flash: $(HEX)
ifeq ($(PROGRAMMER),arduino)
	@test -n "$(PORT)" || { echo "usage: make flash PORT=/dev/ttyACM0 [UPLOAD_BAUD=115200] | make flash PROGRAMMER=usbasp"; exit 2; }
	$(AVRDUDE) -p m328p -c arduino -P $(PORT) -b $(UPLOAD_BAUD) -D -U flash:w:$(HEX):i
else
	$(AVRDUDE) -p m328p -c $(PROGRAMMER) $(if $(PORT),-P $(PORT)) -U flash:w:$(HEX):i
endif

# A release ships two ways onto a board without this Makefile, both made from this build:
# release/rdpwm12.hex (the prebuilt HEX) and release/rdpwm12-arduino.zip (the Arduino IDE sketch
# folder). The IDE wants <folder>/<folder>.ino with every source beside it, flat; only the .ino is
# in git (arduino/rdpwm12/), `make arduino` builds the folder from core/ and hal/avr/ into
# build/arduino/rdpwm12/. `make release-check` (part of `make test`) fails when either release
# file is not what the sources give.
RELEASE_HEX := release/rdpwm12.hex
RELEASE_ZIP := release/rdpwm12-arduino.zip
SKETCH_INO := arduino/rdpwm12/rdpwm12.ino
SKETCH := $(BUILD)/arduino/rdpwm12
MAKE_SKETCH := $(PYTHON) arduino/make_sketch.py

arduino:
	$(MAKE_SKETCH) folder $(SKETCH) $(SKETCH_INO) $(CORE_SRC) $(CORE_HDR) $(HAL_SRC) $(HAL_HDR)

release: $(HEX) arduino
	mkdir -p release && cp $(HEX) $(RELEASE_HEX)
	$(MAKE_SKETCH) zip $(SKETCH) $(RELEASE_ZIP)

release-check: $(HEX) arduino
	@cmp -s $(HEX) $(RELEASE_HEX) || { echo "$(RELEASE_HEX) is not what make builds: run make -C firmware release"; exit 1; }
	@test "$$(cd arduino/rdpwm12 && ls)" = "$$(basename $(SKETCH_INO))" || { echo "arduino/rdpwm12/ holds more than $$(basename $(SKETCH_INO)): the sketch folder is built by make -C firmware arduino"; exit 1; }
	@$(MAKE_SKETCH) check $(SKETCH) $(RELEASE_ZIP)
	@echo "release HEX and Arduino sketch zip match the sources"

size: $(ELF)
	$(AVR_SIZE) --format=avr --mcu=$(MCU) $(ELF) 2>/dev/null || $(AVR_SIZE) -A $(ELF)

clean:
	rm -rf $(BUILD)
