// Heap-allocation counting for the allocation tests (the runtime's act path,
// tests/runtime/test_runtime_noalloc.cpp, and the trainer's stages,
// tests/finetune/test_finetune_alloc.cpp): operator new/delete (every form) and the malloc
// family replaced in the including binary, forwarding to glibc's __libc_* entry points.
// Counts on every thread (the trainer's pool workers included) while g_counting is set.
// Include from exactly one translation unit. Under AddressSanitizer only operator new is
// counted (ASan owns malloc), so DIA_TEST_ASAN callers should skip exact assertions.
#pragma once
// The replacement operators pair operator new with malloc/free by design; GCC's
// -Wmismatched-new-delete cannot see that once it inlines them.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define DIA_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define DIA_TEST_ASAN 1
#endif
#endif

namespace alloc_hooks {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocs{0};
// -DDIA_ALLOC_TRACE: also print a backtrace of every counted allocation (to find one).
#ifdef DIA_ALLOC_TRACE
}
#include <execinfo.h>
#include <unistd.h>
namespace alloc_hooks {
inline void count() {
  if (g_counting.load(std::memory_order_relaxed)) {
    g_allocs.fetch_add(1, std::memory_order_relaxed);
    void* buf[16];
    g_counting = false;
    const int n = backtrace(buf, 16);
    backtrace_symbols_fd(buf, n, 2);
    write(2, "----\n", 5);
    g_counting = true;
  }
}
#else
inline void count() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
#endif
}  // namespace alloc_hooks
using alloc_hooks::count;

#if !defined(DIA_TEST_ASAN)
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);

void* malloc(size_t n) {
  count();
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
  count();
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  count();
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* aligned_alloc(size_t al, size_t n) {
  count();
  return __libc_memalign(al, n);
}
void* memalign(size_t al, size_t n) {
  count();
  return __libc_memalign(al, n);
}
int posix_memalign(void** out, size_t al, size_t n) {
  count();
  void* p = __libc_memalign(al, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
}
#define DIA_RAW_ALLOC(n) __libc_malloc(n)
#define DIA_RAW_ALIGNED(al, n) __libc_memalign(al, n)
#define DIA_RAW_FREE(p) __libc_free(p)
#else
#define DIA_RAW_ALLOC(n) std::malloc(n)
#define DIA_RAW_ALIGNED(al, n) std::aligned_alloc(al, ((n) + (al)-1) / (al) * (al))
#define DIA_RAW_FREE(p) std::free(p)
#endif

void* operator new(size_t n) {
  count();
  if (void* p = DIA_RAW_ALLOC(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](size_t n) {
  count();
  if (void* p = DIA_RAW_ALLOC(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new(size_t n, const std::nothrow_t&) noexcept {
  count();
  return DIA_RAW_ALLOC(n ? n : 1);
}
void* operator new[](size_t n, const std::nothrow_t&) noexcept {
  count();
  return DIA_RAW_ALLOC(n ? n : 1);
}
void* operator new(size_t n, std::align_val_t al) {
  count();
  if (void* p = DIA_RAW_ALIGNED(size_t(al), n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](size_t n, std::align_val_t al) {
  count();
  if (void* p = DIA_RAW_ALIGNED(size_t(al), n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { DIA_RAW_FREE(p); }
void operator delete[](void* p) noexcept { DIA_RAW_FREE(p); }
void operator delete(void* p, size_t) noexcept { DIA_RAW_FREE(p); }
void operator delete[](void* p, size_t) noexcept { DIA_RAW_FREE(p); }
void operator delete(void* p, std::align_val_t) noexcept { DIA_RAW_FREE(p); }
void operator delete[](void* p, std::align_val_t) noexcept { DIA_RAW_FREE(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { DIA_RAW_FREE(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { DIA_RAW_FREE(p); }

