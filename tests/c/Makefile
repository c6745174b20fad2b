# Standalone C test of the C99 API: includes only src/c/shoulder_kinematics.h, compiles the
# hand-written API and the generated kernels with the strict flags below, links with -lm only.
# Run from the top level with `make ctest` (part of `make test`).
API := ../../src/c
GEN := ../../generated
BUILD := build
STRICT := -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wshadow -O2 -ffp-contract=off -fno-math-errno
SOURCES := $(API)/shoulder_kinematics.c $(GEN)/shoulder_gen.c

.PHONY: run clean

run: $(BUILD)/test_shoulder
	./$(BUILD)/test_shoulder

$(BUILD)/test_shoulder: test_shoulder.c $(SOURCES) $(API)/shoulder_kinematics.h $(GEN)/shoulder_gen.h
	mkdir -p $(BUILD)
	$(CC) $(STRICT) -I$(API) -I$(GEN) -o $@ test_shoulder.c $(SOURCES) -lm

clean:
	rm -rf $(BUILD)
