#pragma once
/// \file detail/memory.hpp
/// The memory a solve will take, estimated before anything is allocated, and the limit it is
/// checked against.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>

#if defined(__unix__) || defined(__APPLE__)
#include <unistd.h>
#endif

#include "dpems/concepts.hpp"
#include "dpems/detail/backward_pass.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/detail/large_block.hpp"
#include "dpems/detail/workspace.hpp"
#include "dpems/error.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"
#include "dpems/solution.hpp"

namespace dpems::detail {

/// Physical memory in bytes (0 when unknown).
inline std::size_t physical_memory_bytes() noexcept {
#if defined(_SC_PHYS_PAGES) && defined(_SC_PAGE_SIZE)
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page = sysconf(_SC_PAGE_SIZE);
  if (pages > 0 && page > 0)
    return static_cast<std::size_t>(pages) * static_cast<std::size_t>(page);
#endif
  return 0;
}

/// The memory limit of a solve: Options::memory_limit_bytes, or 3/4 of the physical memory (0:
/// unknown, no limit).
inline std::size_t memory_limit(const Options& opt) {
  if (opt.memory_limit_bytes) return opt.memory_limit_bytes;
  const std::size_t phys = physical_memory_bytes();
  return phys ? phys / 4 * 3 : std::size_t{0};
}

/// Sums and products of sizes, or an InvalidInput when one overflows std::size_t.
struct Bytes {
  std::size_t v = 0;
  static std::size_t mul(std::size_t a, std::size_t b, const char* what) {
    if (a != 0 && b > std::numeric_limits<std::size_t>::max() / a)
      fail_input("memory estimate", std::string("a ") + what + " that fits in 64 bits",
                 std::string("an overflow (") + std::to_string(a) + " x " + std::to_string(b) + ")",
                 "reduce the number of grid points, controls or stages");
    return a * b;
  }
  static std::size_t add(std::size_t a, std::size_t b) {
    if (b > std::numeric_limits<std::size_t>::max() - a)
      fail_input("memory estimate", "a total that fits in 64 bits", "an overflow",
                 "reduce the number of grid points, controls or stages");
    return a + b;
  }
};

/// Bytes of a vector of n elements of `each` bytes.
inline std::size_t heap(std::size_t n, std::size_t each, const char* what) {
  return Bytes::mul(n, each, what);
}
/// Bytes a large block of n elements of `each` bytes occupies (detail/large_block.hpp).
inline std::size_t block(std::size_t n, std::size_t each, const char* what) {
  const std::size_t bytes = Bytes::mul(n, each, what);
  (void)Bytes::add(bytes, huge_page_bytes);  // so that the rounding cannot overflow
  return block_bytes(bytes);
}

template <class M>
MemoryEstimate estimate(const Problem<M>& p, const Options& opt) {
  constexpr std::size_t N = M::state_dim, Mc = M::control_dim;
  const std::size_t P = p.states.size(), C = p.controls.size(), K = p.stages();
  const bool level = opt.final_state == FinalStateMethod::level_set;
  const std::size_t table = heap(P, sizeof(double) * (level ? 2 : 1), "cost table");
  MemoryEstimate e;
  e.control_maps = block(Bytes::mul(K, P, "control map"), ControlMap::width_for(C), "control map");
  e.reachability = ReachableMap::bytes_for(K, P);
  // current + next stage, the stage-0 copy in the result, the kept stages (and with the
  // boundary lines the next stage's table with the lines folded in, for the vector kernels)
  std::size_t tables = opt.final_state == FinalStateMethod::boundary_line ? 4 : 3;
  // the vector kernels' differences along axis 0 of the current and next tables (and of the
  // folded one): counted wherever a vector kernel may run
  if (N <= 4 && opt.kernel != Kernel::portable)
    tables += opt.final_state == FinalStateMethod::boundary_line ? 3 : 2;
  // the kept stages: one block each for the cost and the level tables (StageTables), rounded
  // up to whole huge pages when large (detail/large_block.hpp)
  const std::size_t kept = block(Bytes::mul(kept_stages(opt, K), P, "kept cost-to-go tables"),
                                 sizeof(double), "kept cost-to-go tables");
  e.cost_tables = Bytes::add(Bytes::mul(tables, table, "cost table"),
                             Bytes::mul(kept, level ? 2 : 1, "kept cost-to-go tables"));
  // per stage: reachable share, lo, hi and the admissible arcs (in the backward result and the
  // solution's copy), the arc hash (and its re-evaluation in forward), the boundary lines and
  // their diagnostics; the trajectory: states, controls, stage costs, signals
  std::size_t per_stage = sizeof(double) * 6 + sizeof(std::size_t) * 2 + sizeof(std::uint64_t) * 2;
  if (opt.final_state == FinalStateMethod::boundary_line)
    per_stage += sizeof(BoundaryLine) + sizeof(double) * 4;
  std::size_t signals = 0;
  if constexpr (HasSignals<M>) signals = M::signal_names.size();
  per_stage += (N + Mc + 1 + signals) * sizeof(double);
  e.per_stage = heap(K + 1, per_stage, "per-stage record");
  // the grid's axes (the problem's and the result's copy, the look-ups of non-uniform ones),
  // prepared controls and controls,
  // per-thread scratch, kept point data
  std::size_t axes = 0;
  for (std::size_t d = 0; d < N; ++d) {
    axes += 2 * heap(p.states.axis(d).size(), 8, "axis");
    axes += AxisLookup::bytes_for(p.states.axis(d));  // the vector kernels' cell look-up
  }
  const std::size_t per_control = sizeof(Control<Mc>) + 1 + sizeof(PreparedT<M>);
  const std::size_t threads = threads_for(opt, P, C, segments_of(p.states));
  using Work = Scratch<N, PointDataT<M>, PreparedT<M>>;
  e.workspace = Bytes::add(axes, heap(C, per_control, "prepared controls"));
  e.workspace = Bytes::add(e.workspace, Bytes::mul(threads, sizeof(Work), "scratch"));
  if (caches_point_data<M>(opt))
    e.workspace = Bytes::add(
        e.workspace, heap(segments_of(p.states), sizeof(PointStore<PointDataT<M>, segment_length>),
                          "point data"));
  return e;
}

}  // namespace dpems::detail
