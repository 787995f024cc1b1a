#pragma once
/// \file options.hpp
/// Solver options: an aggregate with defaults, meant for designated initializers:
/// `dpems::Options{.final_state = dpems::FinalStateMethod::penalty, .threads = 1}`.

#include <atomic>
#include <cmath>
#include <cstddef>
#include <functional>
#include <string>

#include "dpems/error.hpp"

namespace dpems {

/// How the final-state target is enforced (see docs/theory.md).
enum class FinalStateMethod {
  /// Elbert, Ebbesen & Guzzella (2013): propagate a level-set function of the target backward and
  /// minimise the cost only over controls that keep the target reachable. No penalty enters the
  /// cost-to-go, so interpolation near the reachability border is not biased. Default.
  level_set,
  /// DPM's form: grid points outside the target at N and infeasible arcs cost
  /// `infeasible_cost`; the cost-to-go is clipped at that value.
  penalty,
  /// Sundström, Ambühl & Guzzella (2010), one state only: the lowest and highest state that can
  /// still reach the target, per stage, by inverting the dynamics; interpolation next to a line
  /// uses the line's exact cost; the forward pass follows the line's control outside the lines.
  boundary_line,
};

/// What happens to a next state outside the state grid.
enum class OutOfGrid {
  infeasible,  ///< the arc is infeasible (default; DPM's behaviour)
  clamp,       ///< the next state is clamped onto the grid boundary
};

/// How the forward simulation picks the control at the true (continuous) state.
enum class ForwardMode {
  /// `value` when every stage's cost table fits in the memory budget (at most 1 GiB and half the
  /// memory limit), `policy` otherwise. Default. `Diagnostics::forward_mode` tells which ran.
  automatic,
  /// Interpolate the stored control map (multilinear over reachable corners, nearest for discrete
  /// control axes). Needs only the control maps.
  policy,
  /// Re-minimise stage cost + interpolated cost-to-go over the control grid. Needs every stage's
  /// cost-to-go table (kept automatically by `solve`).
  value,
};

/// Which inner loop the backward pass runs (`Diagnostics::kernel` tells which ran).
enum class Kernel {
  /// The fastest the CPU and the grid allow, for every final-state method: the AVX-512 kernel
  /// where the CPU has AVX-512 F and DQ; else the AVX2 kernel where the CPU has AVX2 and FMA;
  /// both for grids of one to four axes (a non-uniform axis finds its cells by a table
  /// look-up), and both fused with the model pass for point-split models and vector steps; the
  /// portable loops otherwise (five or more states, other CPUs, an axis whose range is more
  /// than 2^20 times its smallest spacing). Default.
  automatic,
  /// The portable loops on every CPU: results that do not depend on the machine's vector
  /// instructions (the kernels agree to rounding: fused multiply-adds), e.g. for comparisons.
  portable,
  /// The AVX-512 kernel, or an InvalidInput naming why it cannot run (CPU, build or grid).
  avx512,
  /// The AVX2 kernel (x86-64 CPUs with AVX2 and FMA: four points per vector), or an
  /// InvalidInput naming why it cannot run. On an AVX-512 machine it measures what CPUs
  /// without AVX-512 get.
  avx2,
};

/// "automatic", "portable", "avx512" or "avx2".
inline const char* to_string(Kernel k) noexcept {
  switch (k) {
    case Kernel::portable:
      return "portable";
    case Kernel::avx512:
      return "avx512";
    case Kernel::avx2:
      return "avx2";
    default:
      return "automatic";
  }
}

/// "level_set", "penalty" or "boundary_line".
inline const char* to_string(FinalStateMethod m) noexcept {
  switch (m) {
    case FinalStateMethod::level_set:
      return "level_set";
    case FinalStateMethod::penalty:
      return "penalty";
    case FinalStateMethod::boundary_line:
      return "boundary_line";
  }
  return "unknown";
}
/// "automatic", "policy" or "value".
inline const char* to_string(ForwardMode m) noexcept {
  return m == ForwardMode::policy ? "policy" : (m == ForwardMode::value ? "value" : "automatic");
}

/// Options of `backward`, `forward` and `solve`. DPM/DynaProg equivalents: docs/options.md.
struct Options {
  /// Final-state handling; level set by default.
  FinalStateMethod final_state = FinalStateMethod::level_set;
  /// Penalty method: the finite cost of unreachable grid points (DPM's MyInf); the cost-to-go
  /// is clipped at it. 0 (default) = automatic: twice an upper bound of any path's cost,
  /// estimated from the stage costs of every control at a sample of grid points per stage
  /// (docs/final-state.md: a huge value such as 1e10 biases the interpolation next to
  /// unreachable points). An explicit value must exceed any real total cost.
  double infeasible_cost = 0.0;
  /// Next states outside the grid: infeasible (default) or clamped.
  OutOfGrid out_of_grid = OutOfGrid::infeasible;
  /// The one target tolerance, as a fraction of the smallest grid cell (docs/theory.md,
  /// "Targets"), used by every final-state method in the backward and the forward pass: a grid
  /// point or a final state counts as inside the target when it misses it by at most this much.
  /// With the level set it is also the reachability threshold of the level-set values (linear
  /// interpolation leaves tiny positive values behind). 0 = strict.
  double target_tolerance = 1e-3;
  /// Forward simulation mode.
  ForwardMode forward = ForwardMode::automatic;
  /// Worker threads for the backward pass; 0 = all hardware threads. Results are bit-identical
  /// for every thread count.
  unsigned threads = 0;
  /// Keep the cost-to-go table of every stage (needed for value-based forward and for
  /// `BackwardResult::cost[k]`, k > 0). Costs (stages+1) x points x 8 bytes (x2 with level set).
  bool keep_cost_to_go = false;
  /// Keep the cost-to-go tables of the last this many stages (all with keep_cost_to_go). With
  /// ForwardMode::automatic the forward simulation is value-based wherever the next stage's
  /// table was kept and policy-based before: a policy-based path that drifts off the border of
  /// the reachable set is steered back into the target over the kept tail. `solve()` with
  /// ForwardMode::automatic sets it when not every table fits (as many as fit; docs/options.md).
  std::size_t keep_last_stages = 0;
  /// Use the model's split (`prepare` / `step_prepared`) when it has one.
  bool use_split = true;
  /// The backward pass's inner loop: the fastest the CPU and grid allow, or the portable one.
  Kernel kernel = Kernel::automatic;
  /// Refuse a solve whose estimated peak memory exceeds this many bytes; 0 = 3/4 of the
  /// physical memory.
  std::size_t memory_limit_bytes = 0;
  /// Called on the calling thread after each backward stage with (stages done, stages total).
  std::function<void(std::size_t, std::size_t)> progress{};
  /// When non-null and set to true, the backward pass stops at the next stage with `Cancelled`.
  const std::atomic<bool>* cancel = nullptr;

  /// Throws InvalidInput when a field is out of range.
  void validate() const {
    if (!(target_tolerance >= 0 && target_tolerance < 1))
      detail::fail_input("Options::target_tolerance", "a fraction of a grid cell in [0, 1)",
                         detail::num(target_tolerance),
                         "the default 1e-3 suits most grids; 0 is strict");
    if (!std::isfinite(infeasible_cost) || !(infeasible_cost >= 0))
      detail::fail_input("Options::infeasible_cost", "a positive finite cost, or 0 (automatic)",
                         detail::num(infeasible_cost),
                         "leave it at 0 (automatic), or use a value above any real total cost "
                         "(DPM's MyInf)");
  }
};

/// Thrown when `Options::cancel` was set during a solve.
class Cancelled : public RuntimeFailure {
 public:
  using RuntimeFailure::RuntimeFailure;
};

}  // namespace dpems
