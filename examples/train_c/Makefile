# A downstream C program that fine-tunes through an installed dia's training ABI
# (include/dia_train.h, libdia_train.so next to libdia.so), with pkg-config for the paths:
#   PKG_CONFIG_PATH=<dia prefix>/lib/pkgconfig make -C examples/train_c
#   examples/train_c/train_point examples/train_c/point.yaml BASE.dia out.dia [RUN_DIR]
PKG_CONFIG ?= pkg-config
CC ?= cc
CFLAGS ?= -O2
CFLAGS += -std=c99 -Wall -Wextra -Werror -pedantic $(shell $(PKG_CONFIG) --cflags dia)
LDLIBS += -ldia_train $(shell $(PKG_CONFIG) --libs dia) -lm
LDFLAGS += -Wl,-rpath,$(shell $(PKG_CONFIG) --variable=libdir dia)

train_point: train_point.c
	@$(PKG_CONFIG) --exists dia || { echo "pkg-config cannot find dia.pc: set PKG_CONFIG_PATH to <prefix>/lib/pkgconfig" >&2; exit 1; }
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $< $(LDLIBS)

clean:
	rm -f train_point

.PHONY: clean
