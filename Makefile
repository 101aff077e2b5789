# mpsim — build, test and install.
#
#   make              build build/mpsim and build/libmpsim.a (optimised, -Werror)
#   make test         build, then run every test (unit, cases, bad input, fuzz corpus replay)
#   make asan         the same tests with AddressSanitizer + UndefinedBehaviorSanitizer (build-asan/)
#   make fuzz         build the libFuzzer target build-fuzz/fuzz_front (needs clang)
#   make install      install mpsim, libmpsim.a, mpsim.h, mpsim.pc and the man page under PREFIX
#   make gallery      draw the plots of docs/gallery.md from the examples (needs gnuplot)
#
# Variables: CC, PREFIX (/usr/local), BUILD (build), SAN (sanitizer flags for BUILD), KLU_LIBS.

CC      ?= cc
PREFIX  ?= /usr/local
BUILD   ?= build
OPT     ?= -O2 -g
WARN    := -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wmissing-prototypes -Wno-unused-parameter
CFLAGS  += -std=c11 -D_POSIX_C_SOURCE=200809L $(OPT) $(WARN) $(SAN) -Iinclude -Isrc -I/usr/include/suitesparse
# KLU and its companions are linked statically when Debian's archives are there: a process that
# loads five fewer shared libraries starts about a millisecond sooner, which matters for runs of
# a few milliseconds. KLU_LIBS=-lklu links the shared ones.
SSLIB   ?= /usr/lib/x86_64-linux-gnu
KLU_A   := $(foreach l,klu amd colamd btf suitesparseconfig,$(SSLIB)/lib$(l).a)
KLU_LIBS ?= $(if $(strip $(foreach f,$(KLU_A),$(if $(wildcard $(f)),,missing))),-lklu,$(KLU_A))
# The reference LAPACK and BLAS (with gfortran's runtime) are linked statically the same way, for
# the small eigenproblems of *PZ, *TRA and *FRE (src/lapack.c): opening them at run time cost
# about 2 ms of a 9 ms course example. Without the archives (liblapack-dev, libblas-dev,
# libgfortran-12-dev) they are opened at run time as before. REF_LAPACK_LIBS= turns it off.
GCCLIB  ?= $(dir $(shell $(CC) -print-libgcc-file-name 2>/dev/null))
REF_A   := $(SSLIB)/lapack/liblapack.a $(SSLIB)/blas/libblas.a $(GCCLIB)libgfortran.a $(GCCLIB)libquadmath.a
REF_LAPACK_LIBS ?= $(if $(strip $(foreach f,$(REF_A),$(if $(wildcard $(f)),,missing))),,$(REF_A))
ifneq ($(strip $(REF_LAPACK_LIBS)),)
CFLAGS  += -DMPSIM_STATIC_REF_LAPACK
endif
LDLIBS  += $(KLU_LIBS) $(REF_LAPACK_LIBS) $(if $(strip $(REF_LAPACK_LIBS)),-static-libgcc) -ldl -lpthread -lm

LIB_SRC := $(wildcard src/*.c)
LIB_OBJ := $(LIB_SRC:src/%.c=$(BUILD)/obj/%.o)
UNIT_SRC := $(wildcard tests/unit/test_*.c)
UNIT_BIN := $(UNIT_SRC:tests/unit/%.c=$(BUILD)/tests/%)

.PHONY: all test asan fuzz install clean unit gallery

all: $(BUILD)/mpsim

Q ?= @
$(BUILD)/obj/%.o: src/%.c $(wildcard src/*.h) include/mpsim.h
	@mkdir -p $(dir $@)
	@echo "  CC    $<"
	$(Q)$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/libmpsim.a: $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/mpsim: cli/main.c $(BUILD)/libmpsim.a
	$(CC) $(CFLAGS) $< $(BUILD)/libmpsim.a $(LDLIBS) -o $@

$(BUILD)/tests/%: tests/unit/%.c $(BUILD)/libmpsim.a tests/unit/test.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $< $(BUILD)/libmpsim.a $(LDLIBS) -o $@

$(BUILD)/fuzz_replay: tests/fuzz/fuzz_front.c tests/fuzz/replay.c $(BUILD)/libmpsim.a
	$(CC) $(CFLAGS) tests/fuzz/fuzz_front.c tests/fuzz/replay.c $(BUILD)/libmpsim.a $(LDLIBS) -o $@

unit: $(UNIT_BIN)

test: $(BUILD)/mpsim $(UNIT_BIN) $(BUILD)/fuzz_replay
	@BUILD=$(BUILD) sh tests/run_tests.sh

asan:
	$(MAKE) BUILD=build-asan OPT="-O1 -g" SAN="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all" test

FUZZ_FLAGS := -std=c11 -D_POSIX_C_SOURCE=200809L -O1 -g -Iinclude -Isrc -I/usr/include/suitesparse -fsanitize=fuzzer,address,undefined
fuzz: build-fuzz/fuzz_front

build-fuzz/fuzz_front: tests/fuzz/fuzz_front.c $(LIB_SRC) $(wildcard src/*.h)
	@mkdir -p build-fuzz
	clang $(FUZZ_FLAGS) tests/fuzz/fuzz_front.c $(LIB_SRC) $(LDLIBS) -o $@

install: $(BUILD)/mpsim $(BUILD)/libmpsim.a
	install -d $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/lib/pkgconfig $(DESTDIR)$(PREFIX)/include \
	  $(DESTDIR)$(PREFIX)/share/man/man1
	install -m 755 $(BUILD)/mpsim $(DESTDIR)$(PREFIX)/bin/mpsim
	install -m 644 $(BUILD)/libmpsim.a $(DESTDIR)$(PREFIX)/lib/libmpsim.a
	install -m 644 include/mpsim.h $(DESTDIR)$(PREFIX)/include/mpsim.h
	install -m 644 docs/mpsim.1 $(DESTDIR)$(PREFIX)/share/man/man1/mpsim.1
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@VERSION@|0.1.0|g' mpsim.pc.in > $(DESTDIR)$(PREFIX)/lib/pkgconfig/mpsim.pc

gallery: $(BUILD)/mpsim
	sh docs/gallery.sh $(BUILD)/mpsim

clean:
	rm -rf build build-asan build-fuzz
