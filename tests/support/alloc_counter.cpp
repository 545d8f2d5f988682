#include "support/alloc_counter.hpp"

#include <cstdlib>
#include <new>

// Under ASan or TSan their own malloc interceptors stay: GCC says so with __SANITIZE_*__, clang
// (the asan preset) only through __has_feature.
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define TAU_UNDER_SANITIZER 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__) || defined(TAU_UNDER_SANITIZER)
#define TAU_HOOK_MALLOC 0
#else
#define TAU_HOOK_MALLOC 1
#endif

namespace {
// Thread-local, initial-exec: reading them never allocates (this file is linked into the
// executable, so no dynamic TLS block is created lazily).
thread_local bool t_armed = false;
thread_local std::size_t t_allocs = 0;
thread_local std::size_t t_frees = 0;

inline void note_alloc() noexcept {
  if (t_armed) ++t_allocs;
}
inline void note_free(void* p) noexcept {
  if (t_armed && p != nullptr) ++t_frees;
}
}  // namespace

#if TAU_HOOK_MALLOC
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t n) {
  note_alloc();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  note_alloc();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  note_alloc();
  return __libc_realloc(p, n);
}
void free(void* p) {
  note_free(p);
  __libc_free(p);
}
void* memalign(std::size_t align, std::size_t n) {
  note_alloc();
  return __libc_memalign(align, n);
}
void* aligned_alloc(std::size_t align, std::size_t n) {
  note_alloc();
  return __libc_memalign(align, n);
}
int posix_memalign(void** out, std::size_t align, std::size_t n) {
  note_alloc();
  void* p = __libc_memalign(align, n);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
}
static void* raw_alloc(std::size_t n) { return __libc_malloc(n == 0 ? 1 : n); }
static void* raw_alloc_aligned(std::size_t n, std::size_t a) {
  return __libc_memalign(a, n == 0 ? 1 : n);
}
static void raw_free(void* p) { __libc_free(p); }
#else
static void* raw_alloc(std::size_t n) { return std::malloc(n == 0 ? 1 : n); }
static void* raw_alloc_aligned(std::size_t n, std::size_t a) {
  return std::aligned_alloc(a, (n + a - 1) / a * a);
}
static void raw_free(void* p) { std::free(p); }
#endif

static void* counted_new(std::size_t n) {
  note_alloc();
  void* p = raw_alloc(n);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
static void* counted_new_aligned(std::size_t n, std::align_val_t a) {
  note_alloc();
  void* p = raw_alloc_aligned(n, static_cast<std::size_t>(a));
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
static void counted_delete(void* p) noexcept {
  note_free(p);
  raw_free(p);
}

void* operator new(std::size_t n) { return counted_new(n); }
void* operator new[](std::size_t n) { return counted_new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  note_alloc();
  return raw_alloc(n);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  note_alloc();
  return raw_alloc(n);
}
void* operator new(std::size_t n, std::align_val_t a) { return counted_new_aligned(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_new_aligned(n, a); }
void operator delete(void* p) noexcept { counted_delete(p); }
void operator delete[](void* p) noexcept { counted_delete(p); }
void operator delete(void* p, std::size_t) noexcept { counted_delete(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_delete(p); }
void operator delete(void* p, std::align_val_t) noexcept { counted_delete(p); }
void operator delete[](void* p, std::align_val_t) noexcept { counted_delete(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { counted_delete(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { counted_delete(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { counted_delete(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { counted_delete(p); }

namespace tau::test {

AllocationCounter::AllocationCounter() noexcept
    : start_allocs_(t_allocs), start_frees_(t_frees), previous_armed_(t_armed) {
  t_armed = true;
}
AllocationCounter::~AllocationCounter() { t_armed = previous_armed_; }
std::size_t AllocationCounter::count() const noexcept { return t_allocs - start_allocs_; }
std::size_t AllocationCounter::frees() const noexcept { return t_frees - start_frees_; }
bool AllocationCounter::malloc_hooked() noexcept { return TAU_HOOK_MALLOC != 0; }

}  // namespace tau::test
