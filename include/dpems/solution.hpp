#pragma once
/// \file solution.hpp
/// Results: the backward pass (control maps, cost-to-go), the forward trajectory and diagnostics.

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "dpems/detail/large_block.hpp"
#include "dpems/grid.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"

namespace dpems {

/// Outcome of a solve. Only `optimal` comes with a trajectory that meets every constraint.
enum class Status {
  optimal,                ///< the trajectory is feasible and ends inside the target
  infeasible_start,       ///< x0 violates the stage-0 state bounds
  target_unreachable,     ///< the backward pass found no feasible path from x0 to the target
  trajectory_infeasible,  ///< the forward simulation hit an infeasible step (grid too coarse)
  target_missed,          ///< the simulated trajectory ends outside the target (grid too coarse)
  /// The trajectory meets every constraint and ends inside the target, but the backward pass
  /// saw no path from x0 to the target (interpolation diffused a target narrow for the grid),
  /// so the controls were chosen to reach the target, not for the least cost: `total_cost` is
  /// an upper bound of the optimum and can be far above it. A finer grid fixes it.
  suboptimal,
};

/// The status's name ("optimal", "target_unreachable", ...).
inline const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::optimal:
      return "optimal";
    case Status::infeasible_start:
      return "infeasible_start";
    case Status::target_unreachable:
      return "target_unreachable";
    case Status::trajectory_infeasible:
      return "trajectory_infeasible";
    case Status::target_missed:
      return "target_missed";
    case Status::suboptimal:
      return "suboptimal";
  }
  return "unknown";
}

/// Byte estimate of a solve, computed before anything is allocated. Every part that grows with
/// the stages, the grid points or the controls is counted (docs/results.md).
struct MemoryEstimate {
  std::size_t control_maps = 0;  ///< argmin indices of every stage
  std::size_t reachability = 0;  ///< one bit per grid point and stage
  std::size_t cost_tables = 0;   ///< working cost-to-go / level-set tables, plus kept stages
  /// Per-stage records (reachable shares and ranges, boundary lines) and the forward trajectory
  /// (states, controls, stage costs, signals).
  std::size_t per_stage = 0;
  /// Prepared controls, per-thread scratch and kept point data.
  std::size_t workspace = 0;
  /// The sum of the parts.
  std::size_t total() const noexcept {
    return control_maps + reachability + cost_tables + per_stage + workspace;
  }
};

/// The inner loop that ran the backward pass.
enum class KernelUsed {
  portable,  ///< the portable loops (any CPU, any grid, every final-state method)
  avx512,    ///< AVX-512 pass 2 (one to four axes), the model pass separate
  /// AVX-512 with the model's pass fused in: a point-split model, or a vector step (a step
  /// written as a template over its number type, run 8 points per call; docs/concepts.md)
  avx512_fused,
  avx2,        ///< AVX2 pass 2 (one to four axes), the model pass separate
  avx2_fused,  ///< AVX2 with the model's pass fused in (as avx512_fused; 4 points per call)
};

/// "portable", "avx512", "avx512-fused", "avx2" or "avx2-fused".
inline const char* to_string(KernelUsed k) noexcept {
  switch (k) {
    case KernelUsed::avx512:
      return "avx512";
    case KernelUsed::avx512_fused:
      return "avx512-fused";
    case KernelUsed::avx2:
      return "avx2";
    case KernelUsed::avx2_fused:
      return "avx2-fused";
    default:
      return "portable";
  }
}

/// How the vector kernels read the corners of their blocks of 8 (AVX-512) or 4 (AVX2) points
/// (zero for the portable one).
struct KernelPaths {
  /// blocks read with loads: within 16 cells of one row (AVX-512), or consecutive cells
  std::size_t window = 0;
  std::size_t consecutive = 0;  ///< of those, blocks in consecutive cells: plain loads
  std::size_t gather = 0;       ///< blocks whose corners were gathered
};

/// What the solver measured.
struct Diagnostics {
  /// Model evaluations of the backward pass: (stage, point, control) triples with the point
  /// inside the stage's bounds and the control not vetoed by its prepared part.
  std::size_t evaluations = 0;
  std::size_t infeasible_arcs = 0;  ///< of those, infeasible or leaving the next stage's bounds
  double infeasible_share = 0.0;    ///< infeasible_arcs / evaluations
  double backward_s = 0.0;          ///< wall time of the backward pass
  double forward_s = 0.0;           ///< wall time of the forward simulation
  unsigned threads = 1;             ///< threads that ran the backward pass
  /// Threads asked of the system: Options::threads capped at one thread a segment of a stage
  /// (more would have nothing to do), or the automatic choice. More than `threads` only when the
  /// system refused to start some (a process limit): the pass ran on those it got.
  unsigned threads_requested = 1;
  ModelForm model_form = ModelForm::plain;   ///< the form the model was evaluated in
  KernelUsed kernel = KernelUsed::portable;  ///< the inner loop of the backward pass
  /// Points per call of the model's step in the backward pass: 8 (AVX-512) or 4 (AVX2) when
  /// a vector step ran (a step that is a template over its number type, docs/concepts.md),
  /// else 1.
  std::size_t model_lanes = 1;
  KernelPaths kernel_paths{};                      ///< vector kernels: how corners were read
  ForwardMode forward_mode = ForwardMode::policy;  ///< forward mode that ran
  /// Forward simulation: stages whose control was chosen value-based (all with
  /// ForwardMode::value, the kept tail with ForwardMode::automatic, none with policy).
  std::size_t value_forward_stages = 0;
  /// Forward simulation: the cost-to-go the backward pass gave x0 (stage 0's table
  /// interpolated at x0; NaN when a corner of x0's cell does not reach the target, or x0
  /// violates the stage-0 bounds). The trajectory's `total_cost` departs from it by the grid's
  /// interpolation error (docs/results.md).
  double start_cost = std::numeric_limits<double>::quiet_NaN();
  double infeasible_cost = 0.0;       ///< penalty method: the infeasible cost used
  std::size_t control_map_bytes = 0;  ///< bytes of the stored control maps
  std::size_t index_bytes = 0;        ///< bytes per stored control index (1, 2 or 4)
  MemoryEstimate memory{};            ///< estimate made before allocating
  /// Per stage 0..N: share of grid points that reach the target.
  std::vector<double> reachable_share;
  /// Per stage 0..N-1: arcs that were feasible and landed inside the next stage's bounds. A
  /// stage with none cuts every path (the unreachable message names it).
  std::vector<std::size_t> admissible_arcs;
  /// Per stage 0..K: the smallest axis-0 coordinate of a reachable grid point (NaN when none
  /// is reachable): with reachable_hi, the reachable interval of a one-state problem.
  std::vector<double> reachable_lo;
  /// Per stage 0..K: the largest axis-0 coordinate of a reachable grid point (NaN: none).
  std::vector<double> reachable_hi;
  /// Boundary-line method: the lowest state that reaches the target, stage 0..K (NaN: none).
  std::vector<double> boundary_lo;
  /// Boundary-line method: the highest state that reaches the target, stage 0..K (NaN: none).
  std::vector<double> boundary_hi;
};

/// Argmin control indices of every stage and grid point, stored with the smallest unsigned
/// width that fits the number of controls (1, 2 or 4 bytes).
class ControlMap {
 public:
  ControlMap() = default;
  /// A map of `stages` x `points` indices into a grid of `controls` controls, all 0, in one
  /// block of memory (large maps on huge pages, as StageTables). `zero` false leaves the
  /// memory untouched and unset, for the caller to zero (the backward pass does it on all its
  /// threads).
  ControlMap(std::size_t stages, std::size_t points, std::size_t controls, bool zero = true)
      : points_(points), width_(width_for(controls)), bytes_(stages * points * width_, zero) {
    if (zero && bytes_.size()) std::memset(bytes_.get(), 0, bytes_.size());
  }
  /// Bytes per index for a grid of `controls` controls.
  static std::size_t width_for(std::size_t controls) noexcept {
    return controls <= 256 ? 1 : (controls <= 65536 ? 2 : 4);
  }
  std::size_t width() const noexcept { return width_; }         ///< bytes per index
  std::size_t bytes() const noexcept { return bytes_.size(); }  ///< bytes of the whole map
  /// The map's memory, to be zeroed (for the backward pass).
  detail::RawBytes raw() noexcept { return bytes_.raw(true); }
  /// Stores control index `c` for (stage, point).
  void set(std::size_t stage, std::size_t point, std::uint32_t c) noexcept {
    unsigned char* p = bytes_.get() + (stage * points_ + point) * width_;
    if (width_ == 1) {
      *p = static_cast<unsigned char>(c);
    } else if (width_ == 2) {
      const auto v = static_cast<std::uint16_t>(c);
      std::memcpy(p, &v, 2);
    } else {
      std::memcpy(p, &c, 4);
    }
  }
  /// The control index of (stage, point).
  std::uint32_t get(std::size_t stage, std::size_t point) const noexcept {
    const unsigned char* p = bytes_.get() + (stage * points_ + point) * width_;
    if (width_ == 1) return *p;
    if (width_ == 2) {
      std::uint16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    std::uint32_t v;
    std::memcpy(&v, p, 4);
    return v;
  }

 private:
  std::size_t points_ = 0;
  std::size_t width_ = 1;
  detail::BlockArray<unsigned char> bytes_;
};

/// Which grid points reach the target, per stage: one bit per (stage, point) in one flat array
/// (a vector per stage would cost about 70 bytes of overhead per stage on long horizons).
class ReachableMap {
 public:
  ReachableMap() = default;
  /// Stages 0..`stages` of `points` bits each, all false.
  ReachableMap(std::size_t stages, std::size_t points)
      : points_(points), words_(words_for(stages, points), 0) {}
  /// True when grid point `point` reaches the target from stage k.
  bool operator()(std::size_t k, std::size_t point) const noexcept {
    const std::size_t i = k * points_ + point;
    return (words_[i / 64] >> (i % 64)) & 1U;
  }
  /// Marks (k, point) reachable.
  void set(std::size_t k, std::size_t point) noexcept {
    const std::size_t i = k * points_ + point;
    words_[i / 64] |= std::uint64_t{1} << (i % 64);
  }
  /// Bytes of the map.
  std::size_t bytes() const noexcept { return words_.size() * sizeof(std::uint64_t); }
  /// Bytes of a map of (stages + 1) x points bits.
  static std::size_t bytes_for(std::size_t stages, std::size_t points) noexcept {
    return words_for(stages, points) * sizeof(std::uint64_t);
  }
  /// Same size and the same bits.
  bool operator==(const ReachableMap&) const = default;

 private:
  static std::size_t words_for(std::size_t stages, std::size_t points) noexcept {
    return ((stages + 1) * points + 63) / 64;
  }
  std::size_t points_ = 0;
  std::vector<std::uint64_t> words_;
};

/// Kept tables of one value per grid point and stage (the cost-to-go or the level-set function),
/// in one block of memory: `t[k]` is stage k's table as a `std::span<const double>` of one value
/// per grid point (`t[k][q]`, `t[k].data()`, `t[k].size()`, `t[k].begin()`), empty when stage k
/// was not kept; `std::vector<double>(t[k].begin(), t[k].end())` copies one out. One block
/// instead of a vector per stage: its memory is allocated and populated at once (huge pages
/// where Linux offers them), where fresh memory stage by stage costs a page fault per 4 KiB.
class StageTables {
 public:
  StageTables() = default;
  /// Slots for stages 0..`stages`; stages `first`..`stages` get a table of `points` values each
  /// (uninitialised until written). `populate` false leaves the memory untouched, for the
  /// caller to touch first (the backward pass does it on all its threads).
  StageTables(std::size_t stages, std::size_t points, std::size_t first, bool populate = true)
      : slots_(stages + 1),
        points_(points),
        first_(std::min(first, stages + 1)),
        data_((slots_ - first_) * points_, populate) {}

  /// Number of stage slots (stages + 1), 0 when no table was kept.
  std::size_t size() const noexcept { return slots_; }
  bool empty() const noexcept { return slots_ == 0; }  ///< no slot
  /// The first stage with a table (size() when none).
  std::size_t first() const noexcept { return first_; }
  /// Stage k's table (empty when it was not kept or k >= size()).
  std::span<const double> operator[](std::size_t k) const noexcept {
    if (k < first_ || k >= slots_ || data_.size() == 0) return {};
    return {data_.get() + (k - first_) * points_, points_};
  }
  /// Stage k's table, writable.
  std::span<double> operator[](std::size_t k) noexcept {
    if (k < first_ || k >= slots_ || data_.size() == 0) return {};
    return {data_.get() + (k - first_) * points_, points_};
  }
  /// Bytes of the tables (what the memory estimate counts).
  std::size_t bytes() const noexcept { return detail::block_bytes(data_.size() * sizeof(double)); }
  /// The tables' memory, to be faulted in (for the backward pass).
  detail::RawBytes raw() noexcept { return data_.raw(false); }
  /// The same stages kept and equal values.
  bool operator==(const StageTables& o) const noexcept {
    return slots_ == o.slots_ && points_ == o.points_ && first_ == o.first_ &&
           data_.size() == o.data_.size() &&
           std::equal(data_.get(), data_.get() + data_.size(), o.data_.get());
  }

 private:
  std::size_t slots_ = 0, points_ = 0, first_ = 0;
  detail::BlockArray<double> data_;
};

/// Boundary-line method: the two lines of one stage.
struct BoundaryLine {
  double lo = 0;                 ///< lowest state that reaches the target
  double hi = 0;                 ///< highest state that reaches the target
  double cost_lo = 0;            ///< optimal cost-to-go at the lower line
  double cost_hi = 0;            ///< optimal cost-to-go at the upper line
  std::uint32_t control_lo = 0;  ///< the index of the optimal control from the lower line
  std::uint32_t control_hi = 0;  ///< the index of the optimal control from the upper line
  bool empty = false;            ///< no state of this stage reaches the target
};

/// Result of the backward pass: everything the forward simulation needs, reusable for any x0.
template <std::size_t N, std::size_t M>
struct BackwardResult {
  Grid<N> states;                                         ///< the state grid
  ControlGrid<M> controls;                                ///< the control grid
  std::size_t stages = 0;                                 ///< horizon
  FinalStateMethod method = FinalStateMethod::level_set;  ///< the final-state method used
  double infeasible_cost = 1e10;  ///< penalty method: cost of unreachable points (as used)
  /// Penalty method: how far below zero negative stage and terminal costs can take a path's
  /// cost (a bound from a sample; 0 when costs are never negative, or the infeasible cost is
  /// too small to tell). A start whose cost-to-go is at or above infeasible_cost minus it
  /// carries the penalty, even where negative costs took it below infeasible_cost.
  double negative_cost_bound = 0.0;
  /// The target as every pass sees it (docs/theory.md, "Targets"): the problem's target,
  /// widened on each axis to at least one grid cell, and the tolerance band around it in
  /// normalised units (level-set values at or below it count as inside).
  Box<N> target{};
  double target_tolerance = 0.0;       ///< in units of the normalised level set
  ControlMap control_map;              ///< argmin control index per stage and grid point
  ReachableMap reachable;              ///< per stage 0..N: grid point reaches the target
  std::vector<double> cost0;           ///< cost-to-go at stage 0
  std::vector<double> level0;          ///< level-set function at stage 0 (level set only)
  StageTables cost;                    ///< cost-to-go of every stage 0..N (if kept)
  StageTables level;                   ///< level-set function of every stage (if kept)
  std::vector<BoundaryLine> boundary;  ///< boundary lines, stage 0..N (boundary line)
  Diagnostics diagnostics;             ///< what the backward pass measured
  /// A hash (64-bit FNV-1a) of the model's arcs at 27 fixed (stage, grid point, control)
  /// triples and one per stage, as the backward pass evaluated them (feasible, cost, next
  /// state): `forward()` evaluates them again and refuses a result whose problem gives other
  /// arcs (other exogenous data or parameters). 0: not recorded (no check).
  std::uint64_t arc_hash = 0;
  /// The same per stage (the arcs of stage k): `forward()`'s refusal names the stages whose
  /// arcs differ. Empty: not recorded.
  std::vector<std::uint64_t> stage_hash;
  /// A hash of the final bounds and the terminal cost at 17 grid points (0: not recorded).
  std::uint64_t terminal_hash = 0;

  /// Optimal control index at stage k and grid point `point`.
  std::uint32_t control_index(std::size_t k, std::size_t point) const noexcept {
    return control_map.get(k, point);
  }
  /// True when the cost-to-go table (and with the level set, the level table) of stage k was
  /// kept.
  bool has_cost_table(std::size_t k) const noexcept {
    return k < cost.size() && !cost[k].empty() &&
           (method != FinalStateMethod::level_set || (k < level.size() && !level[k].empty()));
  }
  /// True when every stage's cost-to-go table was kept.
  bool has_cost_tables() const noexcept {
    for (std::size_t k = 0; k <= stages; ++k)
      if (!has_cost_table(k)) return false;
    return true;
  }
};

/// A forward-simulated trajectory. `states` has stages+1 entries, `controls` and `stage_costs`
/// one per stage; `signals[j][k]` is signal j at stage k.
template <std::size_t N, std::size_t M>
struct Solution {
  /// The outcome; `optimal` and `suboptimal` come with a trajectory that meets every constraint
  /// (only `optimal` with the least cost).
  Status status = Status::optimal;
  /// For a non-optimal status: the stage at which the best-effort trajectory broke (K = it ran
  /// to the end and ended outside the target; 0 for an infeasible start).
  std::size_t lost_at_stage = 0;
  /// Human-readable explanation of the status.
  std::string message;
  /// Sum of stage costs plus terminal cost (+inf without a trajectory).
  double total_cost = std::numeric_limits<double>::infinity();
  std::vector<State<N>> states;           ///< K+1 states, stage 0..K (empty without a trajectory)
  std::vector<Control<M>> controls;       ///< one control per stage
  std::vector<double> stage_costs;        ///< one stage cost per stage
  std::vector<std::string> signal_names;  ///< the model's signal names (HasSignals)
  std::vector<std::vector<double>> signals;  ///< signals[j][k]: signal j at stage k
  Diagnostics diagnostics;                   ///< what the backward and forward passes measured

  /// True when status == optimal.
  bool ok() const noexcept { return status == Status::optimal; }
};

/// The backward-pass result type of model M.
template <class M>
using BackwardOf = BackwardResult<M::state_dim, M::control_dim>;
/// The solution type of model M.
template <class M>
using SolutionOf = Solution<M::state_dim, M::control_dim>;

}  // namespace dpems
