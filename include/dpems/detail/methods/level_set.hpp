#pragma once
/// \file detail/methods/level_set.hpp
/// The level-set method (Elbert, Ebbesen & Guzzella 2013): the level-set function of the target
/// is propagated backward beside the cost-to-go, and the cost is minimised only over controls
/// that keep the target reachable. Any number of states.

#include <cstddef>

#include "dpems/detail/methods/common.hpp"
#include "dpems/interpolation.hpp"
#include "dpems/options.hpp"
#include "dpems/solution.hpp"

namespace dpems::detail {

template <std::size_t N>
struct LevelSetMethod {
  static constexpr FinalStateMethod id = FinalStateMethod::level_set;
  static constexpr bool level = true;  ///< the kernels propagate a level table
  MethodSetting<N> s;

  /// Stage N: the terminal cost, and the level of the target band, inside the final bounds.
  void terminal(const State<N>& x, double tc, bool in_bounds, double& J, double& L) const {
    J = in_bounds ? tc : s.inf_cost;
    L = in_bounds ? target_level(x, s.band, *s.grid) : s.inf_cost;
  }
  bool reached(double, double L) const noexcept { return L <= s.tolerance; }
  Choice choose(const Minima& m) const noexcept { return m.pick_level(s.inf_cost); }

  // forward pass
  template <std::size_t Mc>
  bool start_reachable(const BackwardResult<N, Mc>& b, const State<N>& x0) const {
    return interpolate(b.states, b.level0.data(), x0) <= s.tolerance;
  }
  /// Value-based forward: one admissible arc into stage k+1.
  /// Policy-based forward: how well a next state keeps the target reachable (1: fully).
  template <std::size_t Mc>
  double score(const BackwardResult<N, Mc>& b, std::size_t k1, const State<N>& next) const {
    return reach_score(b, k1, next);
  }
  template <std::size_t Mc>
  void offer(const BackwardResult<N, Mc>& b, std::size_t k1, const State<N>& next, double cost,
             double c, Minima& m) const {
    const Stencil<N> st = stencil(b.states, next);
    const double j = cost + blend(b.states, b.cost[k1].data(), st);
    m.offer_level(j, blend(b.states, b.level[k1].data(), st), c, s.tolerance);
  }
};

}  // namespace dpems::detail
