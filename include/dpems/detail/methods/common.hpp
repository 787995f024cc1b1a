#pragma once
/// \file detail/methods/common.hpp
/// What the three final-state methods share: the setting of a solve (target band, tolerance,
/// infeasible cost), the running minima of one grid point and the choice made from them. The
/// backward kernels fill the minima lane by lane; the write-back and the value-based forward
/// pass choose from them with the same `pick`.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "dpems/detail/admission.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/grid.hpp"
#include "dpems/interpolation.hpp"
#include "dpems/problem.hpp"
#include "dpems/solution.hpp"

namespace dpems::detail {

/// The setting every method hook sees.
template <std::size_t N>
struct MethodSetting {
  const Grid<N>* grid = nullptr;
  Box<N> band{};           ///< the target as every pass sees it (target_band)
  double tolerance = 0.0;  ///< the target tolerance, normalised (target_tolerance)
  double inf_cost = 1e10;  ///< cost of unreachable points
  State<N> slack{};        ///< rounding slack around bounds
  /// Penalty method: a start cost-to-go at or above it carries the infeasible cost (inf_cost
  /// less BackwardResult::negative_cost_bound)
  double reach_cost = 1e10;
};

/// The one final test of every method: x ends inside the target band within the tolerance.
template <std::size_t N>
bool in_target(const MethodSetting<N>& s, const State<N>& x) noexcept {
  return target_level(x, s.band, *s.grid) <= s.tolerance;
}

/// Share of the interpolation weight of x that falls on grid points from which the target is
/// reachable at stage k; 1 exactly when the unreachable corners' weight is rounding (< 1e-9),
/// so that no decision depends on how the weights were rounded.
template <std::size_t N, std::size_t Mc>
double reach_score(const BackwardResult<N, Mc>& b, std::size_t k, const State<N>& x) {
  const Stencil<N> st = stencil(b.states, x);
  double unreachable = 0.0;
  for (std::size_t corner = 0; corner < (std::size_t{1} << N); ++corner) {
    const auto [w, o] = corner_of(b.states, st, corner);
    if (w > 0 && !b.reachable(k, o)) unreachable += w;
  }
  return unreachable < 1e-9 ? 1.0 : 1.0 - unreachable;
}

/// The chosen cost-to-go, level and control index of a grid point.
struct Choice {
  double J = 0.0, L = 0.0;
  std::uint32_t arg = 0;
};

/// Running minima of one grid point over the controls: the best cost of a control whose next
/// state is strictly inside the level set (bJ, aJ), within the tolerance (bJt, aJt), the
/// smallest level (bL), and the control of rule 3 (aL, its cost jL, its level bLt): the smallest
/// level, ties within level_tie broken by cost. Rule 3 is only used where no control is within
/// the tolerance, so aL, jL and bLt stop following the controls once one is (aJt set); the
/// kernels then skip them. Argmins are control indices (-1: none). The penalty and
/// boundary-line methods use bJ, aJ only.
struct Minima {
  static constexpr double inf = std::numeric_limits<double>::infinity();
  double bJ = inf, aJ = -1, bJt = inf, aJt = -1, bL = inf, aL = -1, jL = inf, bLt = inf;

  /// One admissible arc of cost-to-go j (stage cost + next cost) and level l, control c.
  void offer_level(double j, double l, double c, double tol) noexcept {
    const bool rule3 = aJt < 0;  // (before this control: as the kernels)
    if (l <= 0.0 && j < bJ) bJ = j, aJ = c;
    if (l <= tol && j < bJt) bJt = j, aJt = c;
    bL = std::min(bL, l);
    // a smaller level, or a tie (within level_tie) at a lower cost, as the kernels
    const double dl = l - bLt;
    if (rule3 && (dl < -level_tie || (dl <= level_tie && j < jL))) bLt = l, aL = c, jL = j;
  }
  void offer(double j, double c) noexcept {
    if (j < bJ) bJ = j, aJ = c;
  }
  /// Level set: strictly inside first, then within the tolerance, then the smallest level.
  Choice pick_level(double inf_cost) const noexcept {
    Choice ch{inf_cost, inf_cost, 0};
    if (aJ >= 0)
      ch.J = bJ, ch.arg = static_cast<std::uint32_t>(aJ);
    else if (aJt >= 0)
      ch.J = bJt, ch.arg = static_cast<std::uint32_t>(aJt);
    else if (aL >= 0)
      ch.J = jL, ch.arg = static_cast<std::uint32_t>(aL);
    if (aL >= 0) ch.L = bL;
    return ch;
  }
  /// Penalty and boundary line: the best cost, clipped at the infeasible cost.
  Choice pick(double inf_cost) const noexcept {
    Choice ch{inf_cost, inf_cost, 0};
    if (aJ >= 0) ch.J = std::min(bJ, inf_cost), ch.arg = static_cast<std::uint32_t>(aJ);
    return ch;
  }
  bool any() const noexcept { return aJ >= 0 || aJt >= 0 || aL >= 0; }
  /// The control index of the value-based forward choice: the first tier that has one.
  std::uint32_t best() const noexcept {
    const double a = aJ >= 0 ? aJ : (aJt >= 0 ? aJt : aL);
    return static_cast<std::uint32_t>(a);
  }
};

}  // namespace dpems::detail
