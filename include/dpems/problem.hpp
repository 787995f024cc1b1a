#pragma once
/// \file problem.hpp
/// The DP problem: model, state grid, control grid, exogenous input, stage durations, state
/// bounds and the final-state target.

#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "dpems/concepts.hpp"
#include "dpems/error.hpp"
#include "dpems/grid.hpp"

namespace dpems {

/// An axis-aligned box lo <= x <= hi. The default box is unbounded (it means "the whole grid").
template <std::size_t N>
struct Box {
  /// Lower corner (-inf: unbounded below).
  State<N> lo = filled(-std::numeric_limits<double>::infinity());
  /// Upper corner (+inf: unbounded above).
  State<N> hi = filled(std::numeric_limits<double>::infinity());

  /// True when lo <= x <= hi on every axis (NaN is outside).
  bool contains(const State<N>& x) const noexcept {
    for (std::size_t i = 0; i < N; ++i)
      if (!(x[i] >= lo[i] && x[i] <= hi[i])) return false;
    return true;
  }
  /// A state with every coordinate v.
  static constexpr State<N> filled(double v) noexcept {
    State<N> s{};
    for (auto& e : s) e = v;
    return s;
  }
};

namespace detail {
template <class M>
constexpr std::size_t state_dim_or_1() {
  if constexpr (detail::HasStateDim<M>)
    return M::state_dim;
  else
    return 1;
}
template <class M>
constexpr std::size_t control_dim_or_1() {
  if constexpr (detail::HasControlDim<M>)
    return M::control_dim;
  else
    return 1;
}
template <class M>
struct exogenous_or_empty {
  struct Empty {};
  using type = Empty;
};
template <class M>
requires requires { typename M::Exogenous; }
struct exogenous_or_empty<M> {
  using type = typename M::Exogenous;
};

inline std::string vec_str(const double* v, std::size_t n) {
  std::string s = "(";
  for (std::size_t i = 0; i < n; ++i) s += (i ? ", " : "") + num(v[i]);
  return s + ")";
}
}  // namespace detail

/// A deterministic finite-horizon DP problem. The number of stages is `exogenous.size()`.
template <class M>
struct Problem {
  static_assert(check_model<M>(), "dpems::Problem: M is not a dpems::Model (see above)");

  /// Number of states N (the model's state_dim).
  static constexpr std::size_t state_dim = detail::state_dim_or_1<M>();
  /// Number of controls M (the model's control_dim).
  static constexpr std::size_t control_dim = detail::control_dim_or_1<M>();
  /// The model's per-stage input type.
  using Exogenous = typename detail::exogenous_or_empty<M>::type;

  /// The model (held by value).
  M model{};
  /// State grid (every axis with at least 2 points).
  Grid<state_dim> states{};
  /// Control grid.
  ControlGrid<control_dim> controls{};
  /// One exogenous sample per stage; its length is the horizon.
  std::vector<Exogenous> exogenous{};
  /// Stage durations in seconds: one value for all stages, or one per stage.
  std::vector<double> dt_s{1.0};
  /// State bounds: empty = the grid; one box for every stage; or stages+1 boxes (stage 0..N).
  std::vector<Box<state_dim>> bounds{};
  /// Final-state target x_N in [lo, hi]; the default (unbounded) box means no target.
  Box<state_dim> target{};

  /// Number of stages N.
  std::size_t stages() const noexcept { return exogenous.size(); }
  /// Duration of stage k.
  double dt(std::size_t k) const noexcept { return dt_s.size() == 1 ? dt_s[0] : dt_s[k]; }
  /// The stage descriptor handed to the model.
  Stage stage(std::size_t k) const noexcept { return Stage{k, stages(), dt(k)}; }
  /// State bounds at stage k (0..N) intersected with the grid box.
  Box<state_dim> bounds_at(std::size_t k) const noexcept {
    Box<state_dim> b;
    for (std::size_t i = 0; i < state_dim; ++i) {
      b.lo[i] = states.axis(i).lo();
      b.hi[i] = states.axis(i).hi();
    }
    if (!bounds.empty()) {
      const Box<state_dim>& u = bounds.size() == 1 ? bounds[0] : bounds[k];
      for (std::size_t i = 0; i < state_dim; ++i) {
        b.lo[i] = std::max(b.lo[i], u.lo[i]);
        b.hi[i] = std::min(b.hi[i], u.hi[i]);
      }
    }
    return b;
  }

  /// Throws InvalidInput naming the first malformed part of the problem.
  void validate() const {
    constexpr std::size_t N = state_dim;
    for (std::size_t i = 0; i < N; ++i)
      if (states.axis(i).size() < 2)
        detail::fail_input("Problem::states",
                           std::string("at least 2 grid points on state axis ") + std::to_string(i),
                           std::to_string(states.axis(i).size()) + " point(s)",
                           "a state axis needs a range to interpolate over; use "
                           "Axis::uniform(lo, hi, n) with n >= 2");
    if (controls.size() == 0)
      detail::fail_input("Problem::controls", "a non-empty control grid", "no controls",
                         "build it with ControlGrid(Axis::uniform(lo, hi, n), ...)");
    if (exogenous.empty())
      detail::fail_input("Problem::exogenous", "one sample per stage (at least 1 stage)",
                         "0 samples", "fill exogenous with the per-stage inputs, e.g. the cycle");
    if (dt_s.size() != 1 && dt_s.size() != stages())
      detail::fail_input("Problem::dt_s",
                         std::string("1 value or one per stage (") + std::to_string(stages()) +
                             ": the stages are the exogenous samples)",
                         std::to_string(dt_s.size()) + " values",
                         "give one duration per exogenous sample, or a single duration for "
                         "uniform stages; if the horizon is " +
                             std::to_string(dt_s.size()) +
                             " stages, exogenous needs that many samples");
    for (std::size_t k = 0; k < dt_s.size(); ++k)
      if (!std::isfinite(dt_s[k]) || !(dt_s[k] > 0))
        detail::fail_input("Problem::dt_s", "positive finite stage durations",
                           detail::num(dt_s[k]) + " at index " + std::to_string(k),
                           "stage durations are in seconds and must be > 0");
    if (bounds.size() > 1 && bounds.size() != stages() + 1)
      detail::fail_input("Problem::bounds",
                         std::string("0, 1 or stages+1 boxes (") + std::to_string(stages() + 1) +
                             "; the stages are the exogenous samples)",
                         std::to_string(bounds.size()) + " boxes",
                         "give one box per stage 0..N, including the final stage");
    for (std::size_t k = 0; k < bounds.size(); ++k)
      for (std::size_t i = 0; i < N; ++i) {
        const double lo = bounds[k].lo[i], hi = bounds[k].hi[i];
        if (std::isnan(lo) || std::isnan(hi) || lo > hi)
          detail::fail_input(std::string("Problem::bounds[") + std::to_string(k) + "]",
                             std::string("lo <= hi on state ") + std::to_string(i),
                             std::string("lo = ") + detail::num(lo) + ", hi = " + detail::num(hi),
                             "swap the bounds or widen the box");
        const Box<N> b = bounds_at(bounds.size() == 1 ? 0 : k);
        if (b.lo[i] > b.hi[i])
          detail::fail_input(
              std::string("Problem::bounds[") + std::to_string(k) + "]",
              std::string("a box that overlaps the state grid on state ") + std::to_string(i),
              std::string("[") + detail::num(lo) + ", " + detail::num(hi) + "] vs grid [" +
                  detail::num(states.axis(i).lo()) + ", " + detail::num(states.axis(i).hi()) + "]",
              "extend the grid or move the bounds");
      }
    for (std::size_t i = 0; i < N; ++i) {
      const double lo = target.lo[i], hi = target.hi[i];
      if (std::isnan(lo) || std::isnan(hi) || lo > hi)
        detail::fail_input("Problem::target", std::string("lo <= hi on state ") + std::to_string(i),
                           std::string("lo = ") + detail::num(lo) + ", hi = " + detail::num(hi),
                           std::isnan(lo) || std::isnan(hi)
                               ? "give numbers; for no bound on this state, -inf and +inf "
                                 "(std::numeric_limits<double>::infinity())"
                               : "swap the target bounds");
      if (hi < states.axis(i).lo() || lo > states.axis(i).hi())
        detail::fail_input(
            "Problem::target",
            std::string("a target that overlaps the grid on state ") + std::to_string(i),
            std::string("[") + detail::num(lo) + ", " + detail::num(hi) + "] vs grid [" +
                detail::num(states.axis(i).lo()) + ", " + detail::num(states.axis(i).hi()) + "]",
            "extend the state grid to cover the final-state target");
      // the final stage's bounds cut the target too: a target outside them is out of reach
      // on every grid (before, this ended target_unreachable as if the model were at fault)
      const Box<N> bN = bounds_at(stages());
      if (hi < bN.lo[i] || lo > bN.hi[i])
        detail::fail_input(
            "Problem::target",
            std::string("a target that overlaps the final stage's bounds on state ") +
                std::to_string(i),
            std::string("[") + detail::num(lo) + ", " + detail::num(hi) + "] vs bounds [" +
                detail::num(bN.lo[i]) + ", " + detail::num(bN.hi[i]) + "] at stage " +
                std::to_string(stages()),
            "move the target inside Problem::bounds of the last stage, or widen those bounds");
    }
  }
};

}  // namespace dpems
