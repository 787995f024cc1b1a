#pragma once
/// \file detail/large_block.hpp
/// Memory for the large tables of a backward result, written stage by stage (the kept cost-to-go
/// and level tables, the control map). A block of 4 MiB or more is aligned to 2 MiB and, on
/// Linux, asked to be backed by huge pages (`madvise(MADV_HUGEPAGE)`) and populated in one call
/// (`MADV_POPULATE_WRITE`): the first touch of fresh memory otherwise takes one page fault per
/// 4 KiB, and on a virtual machine those faults cost as much as the DP itself on small grids
/// (measured on this project's CI machine kind: 13 MB of tables, 26 ms of faults on 4 KiB
/// pages, 1 ms so; docs/performance.md, "Session 8"). Both calls are hints: where they fail the
/// memory is ordinary memory.

#include <cstddef>
#include <cstring>
#include <memory>
#include <new>
#include <utility>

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
template <class T>
BlockOf<T> allocate_block(std::size_t count) {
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
    (void)madvise(p, total, MADV_POPULATE_WRITE);
#endif
  }
#endif
  return BlockOf<T>(static_cast<T*>(p), BlockDelete{bytes});
}

/// An owned block of `count` T (trivially copyable) that copies deeply: the storage of
/// StageTables and ControlMap. A moved-from array is empty.
template <class T>
class BlockArray {
 public:
  BlockArray() = default;
  /// `count` elements, uninitialised.
  explicit BlockArray(std::size_t count) : count_(count), data_(allocate_block<T>(count)) {}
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

 private:
  std::size_t count_ = 0;
  BlockOf<T> data_{nullptr, BlockDelete{}};
};

}  // namespace dpems::detail
