#pragma once
/// \file solution.hpp
/// Results: the backward pass (control maps, cost-to-go), the forward trajectory and diagnostics.

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "dpems/detail/boundary_line.hpp"
#include "dpems/grid.hpp"
#include "dpems/options.hpp"

namespace dpems {

/// Outcome of a solve. Only `optimal` comes with a trajectory that meets every constraint.
enum class Status {
  optimal,                ///< the trajectory is feasible and ends inside the target
  infeasible_start,       ///< x0 violates the stage-0 state bounds
  target_unreachable,     ///< the backward pass found no feasible path from x0 to the target
  trajectory_infeasible,  ///< the forward simulation hit an infeasible step (grid too coarse)
  target_missed,          ///< the simulated trajectory ends outside the target (grid too coarse)
};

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
  }
  return "unknown";
}

/// Byte estimate of a solve, computed before anything is allocated.
struct MemoryEstimate {
  std::size_t control_maps = 0;  ///< argmin indices of every stage
  std::size_t reachability = 0;  ///< one bit per grid point and stage
  std::size_t cost_tables = 0;   ///< working cost-to-go / level-set tables, plus kept stages
  std::size_t other = 0;         ///< prepared controls, per-thread scratch
  std::size_t total() const noexcept { return control_maps + reachability + cost_tables + other; }
};

/// What the solver measured.
struct Diagnostics {
  std::size_t evaluations =
      0;  ///< model steps in the backward pass (points x controls x stages, minus vetoed)
  std::size_t infeasible_arcs = 0;                 ///< of those, infeasible or leaving the bounds
  double infeasible_share = 0.0;                   ///< infeasible_arcs / evaluations
  double backward_s = 0.0;                         ///< wall time of the backward pass
  double forward_s = 0.0;                          ///< wall time of the forward simulation
  unsigned threads = 1;                            ///< threads used by the backward pass
  ForwardMode forward_mode = ForwardMode::policy;  ///< forward mode that ran
  /// The inner loop of the backward pass: "avx512-fused" (AVX-512, one or two uniform axes,
  /// a point-split model's pass fused in), "avx512" (the same for other models) or "portable"
  /// (Options::kernel).
  std::string kernel = "portable";
  /// AVX-512 kernel: blocks of 8 points whose corners came from contiguous windows / gathers.
  std::size_t window_blocks = 0, gather_blocks = 0;
  /// AVX-512 kernel: window blocks whose eight points lie in consecutive cells (plain loads).
  std::size_t consecutive_blocks = 0;
  /// Forward simulation: stages whose control was chosen value-based (all with
  /// ForwardMode::value, the kept tail with ForwardMode::automatic, none with policy).
  std::size_t value_forward_stages = 0;
  std::size_t control_map_bytes = 0;  ///< bytes of the stored control maps
  std::size_t index_bytes = 0;        ///< bytes per stored control index (1, 2 or 4)
  MemoryEstimate memory{};            ///< estimate made before allocating
  std::vector<double>
      reachable_share;  ///< per stage 0..N: share of grid points that reach the target
  /// Per stage 0..N: the smallest / largest axis-0 coordinate of a reachable grid point (NaN
  /// when none is reachable): the reachable interval of a one-state problem.
  std::vector<double> reachable_lo, reachable_hi;
  /// Boundary-line method: the lowest / highest state that reaches the target, stage 0..N.
  std::vector<double> boundary_lo, boundary_hi;
};

namespace detail {
/// Argmin control indices of every stage, stored with the smallest unsigned width that fits.
class IndexMap {
 public:
  IndexMap() = default;
  IndexMap(std::size_t stages, std::size_t points, std::size_t controls)
      : points_(points), width_(controls <= 256 ? 1 : (controls <= 65536 ? 2 : 4)) {
    bytes_.resize(stages * points * width_);
  }
  static std::size_t width_for(std::size_t controls) noexcept {
    return controls <= 256 ? 1 : (controls <= 65536 ? 2 : 4);
  }
  std::size_t width() const noexcept { return width_; }
  std::size_t bytes() const noexcept { return bytes_.size(); }
  void set(std::size_t stage, std::size_t point, std::uint32_t c) noexcept {
    unsigned char* p = bytes_.data() + (stage * points_ + point) * width_;
    if (width_ == 1) {
      *p = static_cast<unsigned char>(c);
    } else if (width_ == 2) {
      const auto v = static_cast<std::uint16_t>(c);
      std::memcpy(p, &v, 2);
    } else {
      std::memcpy(p, &c, 4);
    }
  }
  std::uint32_t get(std::size_t stage, std::size_t point) const noexcept {
    const unsigned char* p = bytes_.data() + (stage * points_ + point) * width_;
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
  std::vector<unsigned char> bytes_;
};
}  // namespace detail

/// Result of the backward pass: everything the forward simulation needs, reusable for any x0.
template <std::size_t N, std::size_t M>
struct BackwardResult {
  Grid<N> states;           ///< the state grid
  ControlGrid<M> controls;  ///< the control grid
  std::size_t stages = 0;   ///< horizon
  FinalStateMethod method = FinalStateMethod::level_set;
  double infeasible_cost = 1e10;
  double level_tolerance = 0.0;                 ///< level-set values <= this count as reachable
  detail::IndexMap control_map;                 ///< argmin control index per stage and grid point
  std::vector<std::vector<bool>> reachable;     ///< per stage 0..N: grid point can reach the target
  std::vector<double> cost0;                    ///< cost-to-go at stage 0
  std::vector<double> level0;                   ///< level-set function at stage 0 (level set only)
  std::vector<std::vector<double>> cost;        ///< cost-to-go of every stage 0..N (if kept)
  std::vector<std::vector<double>> level;       ///< level-set function of every stage (if kept)
  std::vector<detail::BoundaryStage> boundary;  ///< boundary lines, stage 0..N (boundary line)
  Diagnostics diagnostics;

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
  Status status = Status::optimal;
  /// For a non-optimal status: the stage at which the best-effort trajectory first broke a
  /// constraint (stages = it ended outside the target; 0 for an infeasible start).
  std::size_t lost_at_stage = 0;
  /// Human-readable explanation of the status.
  std::string message;
  /// Sum of stage costs plus terminal cost (+inf without a trajectory).
  double total_cost = std::numeric_limits<double>::infinity();
  std::vector<State<N>> states;
  std::vector<Control<M>> controls;
  std::vector<double> stage_costs;
  std::vector<std::string> signal_names;
  std::vector<std::vector<double>> signals;
  Diagnostics diagnostics;

  bool ok() const noexcept { return status == Status::optimal; }
};

}  // namespace dpems
