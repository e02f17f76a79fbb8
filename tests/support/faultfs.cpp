// A test-only LD_PRELOAD library that makes writes to chosen files fail like a full disk, so that the
// tests can check what triax does when a write fails (issue 16: temporary files removed, the error
// named, summary.json still written when the shear has finished). The production code has no hook.
//
//   TRIAX_FAULT_PATH   a substring of the paths whose writes fail (unset: the library does nothing)
//   TRIAX_FAULT_FROM   fail from the N-th fopen of a matching path on (1-based; default 1)
//   TRIAX_FAULT_ERRNO  the error (default ENOSPC, "No space left on device")
//
// A matching file is created by the real fopen (as on a full disk, where the open succeeds); every
// fwrite to it then fails with the error and writes nothing. triax writes its checkpoints, samples,
// summary, snapshots and config through stdio (fopen/fwrite), which is what is interposed here.
#include <dlfcn.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace {

constexpr int kSlots = 64;
std::atomic<FILE*> g_failing[kSlots];
std::atomic<int> g_matches{0};

bool matches(const char* path) {
  const char* pat = std::getenv("TRIAX_FAULT_PATH");
  if (!pat || !*pat || !path || !std::strstr(path, pat)) return false;
  const char* from = std::getenv("TRIAX_FAULT_FROM");
  const int n = g_matches.fetch_add(1) + 1;
  return n >= (from ? std::atoi(from) : 1);
}

int fault_errno() {
  const char* e = std::getenv("TRIAX_FAULT_ERRNO");
  return e ? std::atoi(e) : ENOSPC;
}

void mark(FILE* f) {
  for (auto& s : g_failing) {
    FILE* empty = nullptr;
    if (s.compare_exchange_strong(empty, f)) return;
  }
}

bool marked(FILE* f) {
  for (auto& s : g_failing)
    if (s.load() == f) return true;
  return false;
}

void unmark(FILE* f) {
  for (auto& s : g_failing) {
    FILE* cur = f;
    s.compare_exchange_strong(cur, nullptr);
  }
}

template <class Fn> Fn next(const char* name) { return reinterpret_cast<Fn>(dlsym(RTLD_NEXT, name)); }

}  // namespace

extern "C" {

FILE* fopen(const char* path, const char* mode) {
  using Fn = FILE* (*)(const char*, const char*);
  static const Fn real = next<Fn>("fopen");
  FILE* f = real(path, mode);
  if (f && mode && (mode[0] == 'w' || mode[0] == 'a') && matches(path)) mark(f);
  return f;
}

FILE* fopen64(const char* path, const char* mode) {
  using Fn = FILE* (*)(const char*, const char*);
  static const Fn real = next<Fn>("fopen64");
  FILE* f = real(path, mode);
  if (f && mode && (mode[0] == 'w' || mode[0] == 'a') && matches(path)) mark(f);
  return f;
}

size_t fwrite(const void* p, size_t size, size_t n, FILE* f) {
  using Fn = size_t (*)(const void*, size_t, size_t, FILE*);
  static const Fn real = next<Fn>("fwrite");
  if (marked(f)) {
    errno = fault_errno();
    return 0;
  }
  return real(p, size, n, f);
}

int fclose(FILE* f) {
  using Fn = int (*)(FILE*);
  static const Fn real = next<Fn>("fclose");
  unmark(f);
  return real(f);
}

}  // extern "C"
