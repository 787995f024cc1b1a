#pragma once
/// \file detail/large_block.hpp
/// Memory for the large tables of a backward result, written stage by stage (the kept cost-to-go
/// and level tables, the control map). A block of 4 MiB or more is aligned to 2 MiB and, on
/// Linux, asked to be backed by huge pages (`madvise(MADV_HUGEPAGE)`) and populated in one call
/// (`MADV_POPULATE_WRITE`): the first touch of fresh memory otherwise takes one page fault per
/// 4 KiB, and on a virtual machine those faults cost as much as the DP itself on small grids
/// (measured on this project's CI machine kind: 13 MB of tables, 26 ms of faults on 4 KiB
/// pages, 1 ms so; docs/performance-log.md, "Session 8"). Both calls are hints: where they fail the
/// memory is ordinary memory. The backward pass allocates its blocks unpopulated and touches
/// them on all its threads at once (`touch_parallel`: the tables populated, the control map
/// zeroed): the host's first touch of a virtual machine's memory costs about 1.5 ms per MiB on
/// one thread and half that on two (docs/performance-log.md, "Session 12").

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <new>
#include <utility>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace dpems::detail {

/// Blocks from this size up get huge pages.
inline constexpr std::size_t huge_block_min = std::size_t{4} << 20;
/// The huge-page size and alignment.
inline constexpr std::size_t huge_page_bytes = std::size_t{2} << 20;

/// The alignment of a block of `bytes`.
constexpr std::size_t block_alignment(std::size_t bytes) noexcept {
  return bytes >= huge_block_min ? huge_page_bytes : 64;
}
/// The memory a block of `bytes` occupies (rounded up to its alignment: a huge page is
/// populated whole).
constexpr std::size_t block_bytes(std::size_t bytes) noexcept {
  const std::size_t a = block_alignment(bytes);
  return bytes == 0 ? 0 : (bytes + a - 1) / a * a;
}

/// Frees a block of `bytes` with its alignment (the unsized form: clang 14 has no sized
/// deallocation by default).
struct BlockDelete {
  std::size_t bytes = 0;
  void operator()(void* p) const noexcept {
    ::operator delete (p, std::align_val_t{block_alignment(bytes)});
  }
};
/// A block of T (a trivially copyable type).
template <class T>
using BlockOf = std::unique_ptr<T[], BlockDelete>;

/// A block of `count` T, uninitialised; throws std::bad_alloc when there is no memory.
/// `populate`: fault a large block's pages in now, on this thread (false: the first write
/// does).
template <class T>
BlockOf<T> allocate_block(std::size_t count, bool populate = true) {
  if (count == 0) return BlockOf<T>(nullptr, BlockDelete{0});
  const std::size_t bytes = count * sizeof(T);
  const std::size_t total = block_bytes(bytes);
  void* p = ::operator new (total, std::align_val_t{block_alignment(bytes)});
#if defined(__linux__)
  if (bytes >= huge_block_min) {
#if defined(MADV_HUGEPAGE)
    (void)madvise(p, total, MADV_HUGEPAGE);
#endif
#if defined(MADV_POPULATE_WRITE)
    if (populate) (void)madvise(p, total, MADV_POPULATE_WRITE);
#endif
  }
#endif
  (void)populate;
  return BlockOf<T>(static_cast<T*>(p), BlockDelete{bytes});
}

/// The bytes of one block, for touch_parallel: to be set to zero (`zero`) or only faulted in.
struct RawBytes {
  unsigned char* data = nullptr;
  std::size_t size = 0;
  bool zero = false;
};

/// Faults `n` bytes at `p` in (their contents unspecified); zeroes them where the system has
/// no call for it.
inline void populate(unsigned char* p, std::size_t n) noexcept {
#if defined(__linux__) && defined(MADV_POPULATE_WRITE)
  // madvise needs a page-aligned start: the pages touching [p, p + n)
  const std::size_t below = reinterpret_cast<std::uintptr_t>(p) & std::uintptr_t{4095};
  if (madvise(p - below, n + below, MADV_POPULATE_WRITE) == 0) return;
#endif
  std::memset(p, 0, n);
}

/// Touches `blocks` first, in pieces of one huge page spread over `run(tasks, f)`'s threads
/// (f(task, worker), as ThreadPool::run): the first touch of fresh memory, which on a virtual
/// machine costs more than the writes themselves, happens on every thread at once.
template <class Run>
void touch_parallel(const std::vector<RawBytes>& blocks, Run&& run) {
  std::vector<RawBytes> pieces;
  for (const RawBytes& b : blocks)
    for (std::size_t at = 0; at < b.size; at += huge_page_bytes)
      pieces.push_back({b.data + at, std::min(huge_page_bytes, b.size - at), b.zero});
  run(pieces.size(), [&](std::size_t i, unsigned) {
    const RawBytes& q = pieces[i];
    if (q.zero)
      std::memset(q.data, 0, q.size);
    else
      populate(q.data, q.size);
  });
}

/// An owned block of `count` T (trivially copyable) that copies deeply: the storage of
/// StageTables and ControlMap. A moved-from array is empty.
template <class T>
class BlockArray {
 public:
  BlockArray() = default;
  /// `count` elements, uninitialised; `populate` as allocate_block.
  explicit BlockArray(std::size_t count, bool populate = true)
      : count_(count), data_(allocate_block<T>(count, populate)) {}
  /// A deep copy: a block of its own.
  BlockArray(const BlockArray& o) : BlockArray(o.count_) {
    if (count_) std::memcpy(data_.get(), o.data_.get(), count_ * sizeof(T));
  }
  /// A deep copy: a block of its own.
  BlockArray& operator=(const BlockArray& o) {
    if (this != &o) *this = BlockArray(o);
    return *this;
  }
  /// Takes the block; `o` is left empty.
  BlockArray(BlockArray&& o) noexcept
      : count_(std::exchange(o.count_, 0)), data_(std::move(o.data_)) {}
  /// Takes the block; `o` is left empty.
  BlockArray& operator=(BlockArray&& o) noexcept {
    count_ = std::exchange(o.count_, 0);
    data_ = std::move(o.data_);
    return *this;
  }
  ~BlockArray() = default;

  T* get() noexcept { return data_.get(); }              ///< the first element
  const T* get() const noexcept { return data_.get(); }  ///< the first element
  std::size_t size() const noexcept { return count_; }   ///< number of elements
  /// The elements' bytes, to be zeroed (`zero`) or only faulted in by touch_parallel.
  RawBytes raw(bool zero) noexcept {
    return {reinterpret_cast<unsigned char*>(get()), count_ * sizeof(T), zero};
  }

 private:
  std::size_t count_ = 0;
  BlockOf<T> data_{nullptr, BlockDelete{}};
};

}  // namespace dpems::detail
