# A downstream C program that fine-tunes through an installed dia's training ABI
# (include/dia_train.h, libdia_train.so next to libdia.so), with pkg-config for the paths:
#   PKG_CONFIG_PATH=<dia prefix>/lib/pkgconfig make -C examples/train_c
#   examples/train_c/train_point examples/train_c/point.yaml BASE.dia out.dia [RUN_DIR]
# dia_train.pc requires dia.pc, so `pkg-config --libs dia_train` is -ldia_train -ldia.
# (CMake instead: CMakeLists.txt here, find_package(dia COMPONENTS train), dia::dia_train.)
PKG_CONFIG ?= pkg-config
CC ?= cc
CFLAGS ?= -O2
CFLAGS += -std=c99 -Wall -Wextra -Werror -pedantic $(shell $(PKG_CONFIG) --cflags dia_train)
LDLIBS += $(shell $(PKG_CONFIG) --libs dia_train) -lm
LDFLAGS += -Wl,-rpath,$(shell $(PKG_CONFIG) --variable=libdir dia_train)

train_point: train_point.c
	@$(PKG_CONFIG) --exists dia_train || { echo "pkg-config cannot find dia_train.pc: set PKG_CONFIG_PATH to <prefix>/lib/pkgconfig (a prefix installed with the trainer)" >&2; exit 1; }
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $< $(LDLIBS)

clean:
	rm -f train_point

.PHONY: clean
