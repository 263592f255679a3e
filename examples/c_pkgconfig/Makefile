# A downstream C program that uses an installed dia through pkg-config, no CMake:
#   PKG_CONFIG_PATH=<dia prefix>/lib/pkgconfig make -C examples/c_pkgconfig
#   examples/c_pkgconfig/dia_act_c policy.dia
# The rpath lets the program find libdia.so in a prefix the loader does not search
# (drop it for /usr or /usr/local after ldconfig).
PKG_CONFIG ?= pkg-config
CC ?= cc
CFLAGS ?= -O2
CFLAGS += -std=c99 -Wall -Wextra -Werror -pedantic $(shell $(PKG_CONFIG) --cflags dia)
LDLIBS += $(shell $(PKG_CONFIG) --libs dia) -lm
LDFLAGS += -Wl,-rpath,$(shell $(PKG_CONFIG) --variable=libdir dia)

dia_act_c: act.c
	@$(PKG_CONFIG) --exists dia || { echo "pkg-config cannot find dia.pc: set PKG_CONFIG_PATH to <prefix>/lib/pkgconfig" >&2; exit 1; }
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $< $(LDLIBS)

clean:
	rm -f dia_act_c

.PHONY: clean
