# Standalone C tests, compiled with the strict flags below and linked with -lm only.
# test_shoulder: the C99 API (includes only src/c/shoulder_kinematics.h) over the generated
# kernels, built twice like test_vector_libm (the batch loop's atan2 pass is vector_libm's).  test_vector_libm: src/c/vector_libm.h, built twice: with the vector libm (on x86-64
# glibc >= 2.35 with GCC; -lm pulls in libmvec) and with -DSHOULDER_NO_VECTOR_LIBM (the
# portable scalar fallback every other platform gets).
# Run from the top level with `make ctest` (part of `make test`).
API := ../../src/c
GEN := ../../generated
BUILD := build
# -O3 -fopenmp-simd as setup.py builds the extension (the vector loops need both).
STRICT := -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wshadow -O3 -ffp-contract=off \
          -fno-math-errno -fopenmp-simd
SOURCES := $(API)/shoulder_kinematics.c $(API)/fk_fast.c $(GEN)/shoulder_gen.c $(API)/vector_libm.c
VLIBM := $(API)/vector_libm.c $(API)/vector_libm.h

.PHONY: run clean

run: $(BUILD)/test_shoulder $(BUILD)/test_shoulder_portable $(BUILD)/test_vector_libm \
     $(BUILD)/test_vector_libm_portable $(BUILD)/test_dynamics $(BUILD)/test_dynamics_portable
	./$(BUILD)/test_dynamics
	./$(BUILD)/test_dynamics_portable
	./$(BUILD)/test_shoulder
	./$(BUILD)/test_shoulder_portable
	./$(BUILD)/test_vector_libm
	./$(BUILD)/test_vector_libm_portable

$(BUILD)/test_shoulder: test_shoulder.c $(SOURCES) $(API)/shoulder_kinematics.h $(API)/fk_internal.h $(GEN)/shoulder_gen.h $(GEN)/shoulder_gen_inline.h
	mkdir -p $(BUILD)
	$(CC) $(STRICT) -I$(API) -I$(GEN) -o $@ test_shoulder.c $(SOURCES) -lm

$(BUILD)/test_shoulder_portable: test_shoulder.c $(SOURCES) $(API)/shoulder_kinematics.h $(API)/fk_internal.h $(GEN)/shoulder_gen.h $(GEN)/shoulder_gen_inline.h
	mkdir -p $(BUILD)
	$(CC) $(STRICT) -DSHOULDER_NO_VECTOR_LIBM -I$(API) -I$(GEN) -o $@ test_shoulder.c $(SOURCES) -lm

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
	$(CC) $(STRICT) -DSHOULDER_NO_VECTOR_LIBM -I$(API) -o $@ test_vector_libm.c $(API)/vector_libm.c -lm

clean:
	rm -rf $(BUILD)
