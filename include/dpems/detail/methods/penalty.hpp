#pragma once
/// \file detail/methods/penalty.hpp
/// DPM's penalty method: grid points outside the target at N and unreachable points cost the
/// infeasible cost, at which the cost-to-go is clipped. Any number of states.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "dpems/detail/forms.hpp"

#include "dpems/detail/methods/common.hpp"
#include "dpems/interpolation.hpp"
#include "dpems/options.hpp"
#include "dpems/solution.hpp"

namespace dpems::detail {

template <std::size_t N>
struct PenaltyMethod {
  static constexpr FinalStateMethod id = FinalStateMethod::penalty;
  static constexpr bool level = false;
  MethodSetting<N> s;

  /// Stage N: the terminal cost inside the target band (within the tolerance) and the final
  /// bounds, the infeasible cost elsewhere.
  void terminal(const State<N>& x, double tc, bool in_bounds, double& J, double& L) const {
    J = (in_bounds && in_target(s, x)) ? std::min(tc, s.inf_cost) : s.inf_cost;
    L = 0.0;
  }
  bool reached(double J, double) const noexcept { return J < s.inf_cost; }
  Choice choose(const Minima& m) const noexcept { return m.pick(s.inf_cost); }

  // forward pass
  template <std::size_t Mc>
  bool start_reachable(const BackwardResult<N, Mc>& b, const State<N>& x0) const {
    // (below reach_cost, not inf_cost: with negative stage costs a start that carries the
    // penalty costs less than it; a trial's unreachable fishery target was target_missed at
    // a cost of -1098.9, the penalty 4000 less 5100 of catch)
    return interpolate(b.states, b.cost0.data(), x0) < std::min(s.inf_cost, s.reach_cost);
  }
  /// Policy-based forward: how well a next state keeps the target reachable (1: fully).
  template <std::size_t Mc>
  double score(const BackwardResult<N, Mc>& b, std::size_t k1, const State<N>& next) const {
    return reach_score(b, k1, next);
  }
  /// Value-based forward: the cheapest arc whose next state depends on reachable grid points
  /// only (bJ), else the cheapest arc (bJt). With a penalty scaled to the problem, a next state
  /// with a small weight on an unreachable corner can look cheapest and end the trajectory just
  /// outside the target; the backward pass's choice is the same as before.
  template <std::size_t Mc>
  void offer(const BackwardResult<N, Mc>& b, std::size_t k1, const State<N>& next, double cost,
             double c, Minima& m) const {
    const double j = cost + interpolate(b.states, b.cost[k1].data(), next);
    if (reach_score(b, k1, next) >= 1.0) m.offer(j, c);
    if (j < m.bJt) m.bJt = j, m.aJt = c;
  }
};

/// Points per stage at which `path_cost_bounds` evaluates every control.
inline constexpr std::size_t infeasible_cost_samples = 32;

/// Bounds of any path's cost from a sample: `abs` sums over the stages the largest |stage cost|
/// of a feasible arc from a sample of grid points (up to 32, spread over the grid) under every
/// control, plus the largest |terminal cost| on the grid (the penalty method's automatic
/// infeasible cost is twice it: large enough that no real path costs as much, small enough that
/// blending it into the cost-to-go next to unreachable points does not swamp the real costs; a
/// fixed 1e10 does: docs/final-state.md); `negative` sums the largest negative parts alike, how
/// far below zero costs can take a path (0 for costs that are never negative).
struct CostBounds {
  double abs = 0.0, negative = 0.0;
};
template <class M>
CostBounds path_cost_bounds(const Problem<M>& p, ModelForm form) {
  constexpr std::size_t N = M::state_dim;
  const std::size_t P = p.states.size(), C = p.controls.size();
  const std::size_t n = std::min(P, infeasible_cost_samples);
  std::vector<State<N>> xs(n);
  for (std::size_t i = 0; i < n; ++i) xs[i] = p.states.point(n == 1 ? 0 : i * (P - 1) / (n - 1));
  CostBounds b;
  for (std::size_t k = 0; k < p.stages(); ++k) {
    const Stage st = p.stage(k);
    double worst = 0.0, below = 0.0;
    for (std::size_t c = 0; c < C; ++c) {
      const Control<M::control_dim> u = p.controls.control(c);
      for (const State<N>& x : xs) {
        const StepResult<N> r = evaluate_arc(p.model, form, x, u, p.exogenous[k], st);
        if (r.feasible && std::isfinite(r.cost)) {
          worst = std::max(worst, std::abs(r.cost));
          below = std::max(below, -r.cost);
        }
      }
    }
    b.abs += worst;
    b.negative += below;
  }
  if constexpr (HasTerminalCost<M>) {
    double tmax = 0.0, tbelow = 0.0;
    for (std::size_t q = 0; q < P; ++q) {
      const double tc = static_cast<double>(p.model.terminal_cost(p.states.point(q)));
      if (std::isfinite(tc)) tmax = std::max(tmax, std::abs(tc)), tbelow = std::max(tbelow, -tc);
    }
    b.abs += tmax;
    b.negative += tbelow;
  }
  return b;
}

/// The automatic infeasible cost of a path-cost bound (CostBounds::abs of path_cost_bounds).
inline double automatic_infeasible_cost(double bound) {
  const double inf = 2.0 * bound;
  return std::isfinite(inf) && inf > 0 ? inf : (inf > 0 ? 1e10 : 1.0);
}

}  // namespace dpems::detail
