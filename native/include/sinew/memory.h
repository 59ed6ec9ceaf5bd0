#pragma once
// Per-voxel arrays on transparent huge pages. Region merging touches a gigabyte of fresh
// memory on a 512^3 volume; with 4 KiB pages its page faults alone took 4 s here (a
// paravirtualised kernel), and union-find's scattered reads missed the TLB. Small arrays
// keep the ordinary heap. resize(n) and vector(n) leave elements uninitialised, so that
// the first touch can happen in parallel where they are filled.
//
// Also the process-wide memory limit: readers (and any stage that allocates in proportion to
// its input) ask check_allocation() before allocating, so that a corrupt header or a volume
// too large for the machine ends in a clear error instead of std::bad_alloc, swapping, or the
// kernel's OOM killer.
#include <cstddef>
#include <cstdlib>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include <sys/mman.h>

namespace sinew {

// The largest single allocation (bytes) a reader or stage may make. Default: half of the
// smallest of physical memory, RLIMIT_AS (when set) and the cgroup's memory.max (when set), so
// that one volume plus its copies fit. The environment variable SINEW_MEMORY_LIMIT overrides the
// default: bytes, or a number with a K, M, G or T suffix (powers of 1024, e.g. "4G"); a
// malformed value makes memory_limit() throw sinew::Error naming it.
std::size_t memory_limit();
// Sets the limit for this process (bytes); 0 returns to the default (environment or machine).
void set_memory_limit(std::size_t bytes);
// The default without any override (environment variable ignored).
std::size_t machine_memory_limit();
// Throws before an allocation of `bytes` that exceeds memory_limit(): a FileError naming `path`
// when a path is given (readers), else an Error. `what` says what needs the memory ("the
// 512x512x400 volume", "the decompressed data"). Sizes that overflowed are passed as SIZE_MAX.
void check_allocation(std::size_t bytes, const std::string& what, const std::string& path = "");

template <class T>
struct HugePageAllocator {
  using value_type = T;
  static constexpr std::size_t kPage = std::size_t(2) << 20;

  HugePageAllocator() = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) {}

  T* allocate(std::size_t n) {
    const std::size_t bytes = n * sizeof(T);
    if (bytes < 2 * kPage) {
      if (void* p = std::malloc(bytes ? bytes : 1)) return static_cast<T*>(p);
      throw std::bad_alloc();
    }
    void* p = std::aligned_alloc(kPage, (bytes + kPage - 1) / kPage * kPage);
    if (!p) throw std::bad_alloc();
    madvise(p, bytes, MADV_HUGEPAGE);  // advice only: without THP it is ordinary memory
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) { std::free(p); }

  template <class U>
  void construct(U* p) noexcept { ::new (static_cast<void*>(p)) U; }  // default-init: no fill
  template <class U, class... A>
  void construct(U* p, A&&... a) { ::new (static_cast<void*>(p)) U(std::forward<A>(a)...); }

  template <class U>
  bool operator==(const HugePageAllocator<U>&) const { return true; }
  template <class U>
  bool operator!=(const HugePageAllocator<U>&) const { return false; }
};

template <class T>
using VoxelVector = std::vector<T, HugePageAllocator<T>>;

}  // namespace sinew
