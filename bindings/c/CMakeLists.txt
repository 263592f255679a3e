# libdia.so: the C ABI over the runtime (include/dia.h).
