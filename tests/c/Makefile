# Standalone C tests, compiled with the strict flags below and linked with -lm only.
# test_shoulder: the C99 API (includes only src/c/shoulder_kinematics.h) over the generated
# kernels, built twice like test_vector_libm (the batch loop's atan2 pass is vector_libm's).  test_vector_libm: src/c/vector_libm.h, built twice: with the vector libm (on x86-64
# glibc >= 2.35 with GCC; -lm pulls in libmvec) and with -DSHOULDER_NO_VECTOR_LIBM (the
# portable scalar fallback every other platform gets).
# test_vector_libm_noomp: the vector build without -fopenmp-simd (it must compile clean and
# still call libmvec: the test checks shoulder_vector_libm() against the symbols it links).
# The portable builds go without -fopenmp-simd too (every source compiles clean either way).
# test_general_three: the three-leg FK with every field (src/c/general_three.c on a built
# robot, shoulder_fk_three_full on the eq 8 model), strict and sanitized.
# test_shoulder_sanitized: the default build under -fsanitize=address,undefined (any report
# is fatal); -O1 keeps its compile time down (~20 s CPU).
# Run from the top level with `make ctest` (part of `make test`).
API := ../../src/c
GEN := ../../generated
BUILD := build
# -O3 -fopenmp-simd as setup.py builds the extension (the vector loops need both).
BASE := -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wshadow -ffp-contract=off \
        -fno-math-errno
STRICT := $(BASE) -O3 -fopenmp-simd
NOOMP := $(BASE) -O3
SANITIZE := $(BASE) -O1 -g -fopenmp-simd -fsanitize=address,undefined -fno-sanitize-recover=all \
            -fno-omit-frame-pointer
SOURCES := $(API)/shoulder_kinematics.c $(API)/fk_fast.c $(GEN)/shoulder_gen.c $(API)/vector_libm.c
VLIBM := $(API)/vector_libm.c $(API)/vector_libm.h

.PHONY: run clean

run: $(BUILD)/test_shoulder $(BUILD)/test_shoulder_portable $(BUILD)/test_vector_libm \
     $(BUILD)/test_vector_libm_portable $(BUILD)/test_vector_libm_noomp \
     $(BUILD)/test_shoulder_sanitized $(BUILD)/test_dynamics $(BUILD)/test_dynamics_portable \
     $(BUILD)/test_general_three $(BUILD)/test_general_three_sanitized
	./$(BUILD)/test_dynamics
	./$(BUILD)/test_dynamics_portable
	./$(BUILD)/test_shoulder
	./$(BUILD)/test_shoulder_portable
	./$(BUILD)/test_vector_libm
	./$(BUILD)/test_vector_libm_portable
	./$(BUILD)/test_vector_libm_noomp
	ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 ./$(BUILD)/test_shoulder_sanitized
	./$(BUILD)/test_general_three
	ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 ./$(BUILD)/test_general_three_sanitized

$(BUILD)/test_shoulder: test_shoulder.c $(SOURCES) test_util.h $(API)/shoulder_kinematics.h $(API)/fk_internal.h $(GEN)/shoulder_gen.h $(GEN)/shoulder_gen_inline.h
	mkdir -p $(BUILD)
	$(CC) $(STRICT) -I$(API) -I$(GEN) -o $@ test_shoulder.c $(SOURCES) -lm

$(BUILD)/test_shoulder_portable: test_shoulder.c $(SOURCES) test_util.h $(API)/shoulder_kinematics.h $(API)/fk_internal.h $(GEN)/shoulder_gen.h $(GEN)/shoulder_gen_inline.h
	mkdir -p $(BUILD)
	$(CC) $(NOOMP) -DSHOULDER_NO_VECTOR_LIBM -I$(API) -I$(GEN) -o $@ test_shoulder.c $(SOURCES) -lm

$(BUILD)/test_shoulder_sanitized: test_shoulder.c $(SOURCES) test_util.h $(API)/shoulder_kinematics.h $(API)/fk_internal.h $(GEN)/shoulder_gen.h $(GEN)/shoulder_gen_inline.h
	mkdir -p $(BUILD)
	$(CC) $(SANITIZE) -I$(API) -I$(GEN) -o $@ test_shoulder.c $(SOURCES) -lm

# test_general_three: src/c/general_three.c (the general model's three-leg FK) over
# legmodel.c and the shared three-leg core, strict and under the sanitizers.
G3 := $(API)/general_three.c $(API)/legmodel.c $(SOURCES)
G3_DEPS := test_general_three.c test_util.h $(G3) $(API)/general_three.h $(API)/legmodel.h \
           $(API)/shoulder_kinematics.h $(API)/fk_internal.h $(GEN)/shoulder_gen.h \
           $(GEN)/shoulder_gen_inline.h

$(BUILD)/test_general_three: $(G3_DEPS)
	mkdir -p $(BUILD)
	$(CC) $(STRICT) -I$(API) -I$(GEN) -o $@ test_general_three.c $(G3) -lm

$(BUILD)/test_general_three_sanitized: $(G3_DEPS)
	mkdir -p $(BUILD)
	$(CC) $(SANITIZE) -I$(API) -I$(GEN) -o $@ test_general_three.c $(G3) -lm

# test_dynamics: src/c/dynamics.c (kinetics batch loops) over the generated kernels, both builds.
DYN := $(API)/dynamics.c $(GEN)/shoulder_gen.c $(API)/vector_libm.c
DYN_DEPS := test_dynamics.c $(DYN) $(API)/dynamics.h $(GEN)/shoulder_gen.h $(GEN)/shoulder_gen_inline.h

$(BUILD)/test_dynamics: $(DYN_DEPS)
	mkdir -p $(BUILD)
	$(CC) $(STRICT) -I$(API) -I$(GEN) -o $@ test_dynamics.c $(DYN) -lm

$(BUILD)/test_dynamics_portable: $(DYN_DEPS)
	mkdir -p $(BUILD)
	$(CC) $(STRICT) -DSHOULDER_NO_VECTOR_LIBM -I$(API) -I$(GEN) -o $@ test_dynamics.c $(DYN) -lm

$(BUILD)/test_vector_libm: test_vector_libm.c $(VLIBM)
	mkdir -p $(BUILD)
	$(CC) $(STRICT) -I$(API) -o $@ test_vector_libm.c $(API)/vector_libm.c -lm

$(BUILD)/test_vector_libm_portable: test_vector_libm.c $(VLIBM)
	mkdir -p $(BUILD)
	$(CC) $(NOOMP) -DSHOULDER_NO_VECTOR_LIBM -I$(API) -o $@ test_vector_libm.c $(API)/vector_libm.c -lm

$(BUILD)/test_vector_libm_noomp: test_vector_libm.c $(VLIBM)
	mkdir -p $(BUILD)
	$(CC) $(NOOMP) -I$(API) -o $@ test_vector_libm.c $(API)/vector_libm.c -lm

clean:
	rm -rf $(BUILD)
