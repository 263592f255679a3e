// The act paths allocate nothing after dia_session_create() (dia.h "Real-time rules").
//
// Counting hooks: operator new/delete (every form) are replaced in this binary, and so are
// malloc/calloc/realloc/free/aligned_alloc/memalign/posix_memalign, forwarding to glibc's
// __libc_* entry points. The ABI is linked statically (dia_c_abi objects) so every
// allocation the runtime could make goes through these hooks. Under AddressSanitizer the
// malloc family belongs to ASan's interceptors, so only the operator new count is kept
// there (the runtime allocates only through operator new).
// The replacement operators below pair operator new with malloc/free by design; GCC's
// -Wmismatched-new-delete cannot see that once it inlines them.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <new>
#include <vector>

#include "dia.h"
#include "runtime/checkpoint/checkpoint.h"
#include "runtime/checkpoint/random_model.h"

#if defined(__SANITIZE_ADDRESS__)
#define DIA_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define DIA_TEST_ASAN 1
#endif
#endif

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocs{0};
inline void count() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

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

namespace {

class NoAlloc : public ::testing::Test {
 protected:
  void SetUp() override {
    dia::checkpoint::RandomModelSpec spec;  // Avoid dimensions, narrow MLP: 10k calls stay fast
    spec.mlp_dims = {32, 32, 32};
    bytes_ = dia::checkpoint::serialize(dia::checkpoint::make_random_model(spec, 8));
    ASSERT_EQ(dia_policy_load_buffer(bytes_.data(), bytes_.size(), &policy_), DIA_OK);
    dia_session_params p = dia_session_default_params();
    p.max_batch = 8;
    p.deterministic = 0;
    ASSERT_EQ(dia_session_create(policy_, &p, &session_), DIA_OK);
    obs_.assign(8 * 4, 0.2f);
    act_.assign(8 * 8, 0);
    chain_.assign(8 * 88, 0);
  }
  void TearDown() override {
    dia_session_free(session_);
    dia_policy_free(policy_);
  }
  template <class F>
  long allocations_over(int calls, F&& f) {
    g_allocs = 0;
    g_counting = true;
    for (int i = 0; i < calls; ++i) f(i);
    g_counting = false;
    return g_allocs.load();
  }
  std::vector<uint8_t> bytes_;
  dia_policy* policy_ = nullptr;
  dia_session* session_ = nullptr;
  std::vector<float> obs_, act_, chain_;
};

// The hooks work: an allocation while counting is seen (guards against a test that can
// never fail because the hooks are not in use).
TEST_F(NoAlloc, HooksSeeAllocations) {
  const long n = allocations_over(1, [](int) {
    std::vector<int>* v = new std::vector<int>(100);
    delete v;
  });
  EXPECT_GE(n, 2);
#if !defined(DIA_TEST_ASAN)
  const long m = allocations_over(1, [](int) { std::free(std::malloc(64)); });
  EXPECT_EQ(m, 1);
#endif
}

TEST_F(NoAlloc, Act) {
  int bad = 0;
  const long n = allocations_over(10000, [&](int) {
    bad += dia_policy_act(session_, obs_.data(), 4, act_.data(), 8) != DIA_OK;
  });
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(n, 0);
}

TEST_F(NoAlloc, ActChain) {
  int bad = 0;
  const long n = allocations_over(10000, [&](int) {
    bad += dia_policy_act_chain(session_, obs_.data(), 4, act_.data(), 8, chain_.data(), 88) != DIA_OK;
  });
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(n, 0);
}

TEST_F(NoAlloc, ActBatchAndReseed) {
  int bad = 0;
  const long n = allocations_over(10000, [&](int i) {
    const size_t b = size_t(1 + i % 8);
    bad += dia_policy_act_batch(session_, b, obs_.data(), b * 4, act_.data(), b * 8,
                                (i & 1) ? chain_.data() : nullptr, (i & 1) ? b * 88 : 0) != DIA_OK;
    if (i % 1000 == 0) bad += dia_session_reseed(session_, uint64_t(i)) != DIA_OK;
  });
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(n, 0);
}

}  // namespace

#if !defined(DIA_TEST_ASAN)
int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
#else
int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  std::printf("AddressSanitizer build: malloc-family hooks disabled, counting operator new only\n");
  return RUN_ALL_TESTS();
}
#endif
