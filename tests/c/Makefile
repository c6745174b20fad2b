# Standalone C test of the generated kinematics: includes only generated/shoulder_kinematics.h,
# compiles the generated .c with the strict flags below, links with -lm only.
# Run from the top level with `make ctest` (part of `make test`).
GEN := ../../generated
BUILD := build
STRICT := -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wshadow -O2 -ffp-contract=off -fno-math-errno

.PHONY: run clean

run: $(BUILD)/test_shoulder
	./$(BUILD)/test_shoulder

$(BUILD)/test_shoulder: test_shoulder.c $(GEN)/shoulder_kinematics.c $(GEN)/shoulder_kinematics.h
	mkdir -p $(BUILD)
	$(CC) $(STRICT) -I$(GEN) -o $@ test_shoulder.c $(GEN)/shoulder_kinematics.c -lm

clean:
	rm -rf $(BUILD)
