#pragma once
/// \file detail/admission.hpp
/// When an arc is admissible, and when a state is inside the target: the definitions every pass
/// uses. The vector kernels (kernels/portable.hpp, kernels/avx512.hpp) implement the same
/// predicate lane by lane and are checked against it (tests/test_kernels.cpp).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>

#include "dpems/concepts.hpp"
#include "dpems/error.hpp"
#include "dpems/grid.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"

namespace dpems::detail {

template <std::size_t N>
std::string state_str(const State<N>& x) {
  return vec_str(x.data(), N);
}

/// Half-width of the rounding band around bounds, per axis (rounding in the model's arithmetic
/// must not turn a next state exactly on a bound into an infeasible arc): 1e-12 of the span.
template <std::size_t N>
State<N> bound_slack(const Grid<N>& g) noexcept {
  State<N> e{};
  for (std::size_t i = 0; i < N; ++i) e[i] = 1e-12 * (g.axis(i).hi() - g.axis(i).lo());
  return e;
}

template <std::size_t N>
bool inside(const State<N>& x, const Box<N>& b, const State<N>& slack) noexcept {
  for (std::size_t i = 0; i < N; ++i)
    if (!(x[i] >= b.lo[i] - slack[i] && x[i] <= b.hi[i] + slack[i])) return false;
  return true;
}

/// The target tolerance in the normalised units of the level-set function (state / grid span):
/// `fraction` of the smallest grid cell.
template <std::size_t N>
double target_tolerance(const Grid<N>& g, double fraction) noexcept {
  double cell = 1.0;
  for (std::size_t i = 0; i < N; ++i) {
    const Axis& a = g.axis(i);
    double smallest = a.hi() - a.lo();
    for (std::size_t j = 1; j < a.size(); ++j) smallest = std::min(smallest, a[j] - a[j - 1]);
    cell = std::min(cell, smallest / (a.hi() - a.lo()));
  }
  return fraction * cell;
}

/// The target every pass uses: the problem's target intersected with the grid box and, on each
/// axis where it is narrower than the grid cell at its centre, widened to that cell, centred on
/// it. A grid cannot resolve a finer target: a point target lo == hi becomes the cell-wide band
/// around the point, and the trajectory ends within half a cell of it.
template <std::size_t N>
Box<N> target_band(const Box<N>& target, const Grid<N>& g) noexcept {
  Box<N> b;
  for (std::size_t i = 0; i < N; ++i) {
    const Axis& a = g.axis(i);
    double lo = std::max(target.lo[i], a.lo()), hi = std::min(target.hi[i], a.hi());
    const double centre = 0.5 * (lo + hi);
    const Axis::Cell c = a.locate(std::clamp(centre, a.lo(), a.hi()));
    const double cell = a[c.index + 1] - a[c.index];
    // (a target one cell wide up to rounding is one cell wide: it is not widened)
    if (hi - lo < cell * (1 - 1e-9)) {
      lo = std::max(a.lo(), centre - 0.5 * cell);
      hi = std::min(a.hi(), centre + 0.5 * cell);
    }
    b.lo[i] = lo;
    b.hi[i] = hi;
  }
  return b;
}

/// The grid cells (of the axis's mean spacing) that the target [lo, hi] spans inside axis `a`;
/// 0 when it does not overlap the axis.
inline double target_cells(const Axis& a, double lo, double hi) noexcept {
  if (a.size() < 2) return 0.0;
  const double w = std::min(hi, a.hi()) - std::max(lo, a.lo());
  return std::max(w, 0.0) / ((a.hi() - a.lo()) / static_cast<double>(a.size() - 1));
}

/// Level-set function of a target band: max_i max(lo_i - x_i, x_i - hi_i) / span_i (<= 0
/// inside). A state is inside the target when its level is at most the target tolerance.
template <std::size_t N>
double target_level(const State<N>& x, const Box<N>& band, const Grid<N>& g) noexcept {
  double l = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < N; ++i) {
    const double span = g.axis(i).hi() - g.axis(i).lo();
    l = std::max(l, std::max(band.lo[i] - x[i], x[i] - band.hi[i]) / span);
  }
  return l;
}

/// The verdict on one arc.
enum class ArcVerdict {
  admissible,    ///< feasible, finite, inside the next stage's bounds
  inadmissible,  ///< infeasible, or leaving the next stage's bounds
  bad,           ///< reported feasible with a non-finite cost or next state (a model bug)
};

/// The admission rule of an arc into stage k+1: feasible; finite cost and next state; the next
/// state clamped onto the grid with OutOfGrid::clamp; inside the stage's bounds widened by the
/// rounding slack.
template <std::size_t N>
struct Admission {
  State<N> lo{}, hi{};              ///< the next stage's bounds with slack
  State<N> clamp_lo{}, clamp_hi{};  ///< the grid box (clamp) or +-inf

  ArcVerdict operator()(StepResult<N>& r) const noexcept {
    if (!r.feasible) return ArcVerdict::inadmissible;
    bool finite = std::isfinite(r.cost);
    for (std::size_t d = 0; d < N; ++d) finite = finite && std::isfinite(r.next[d]);
    if (!finite) return ArcVerdict::bad;
    bool ok = true;
    for (std::size_t d = 0; d < N; ++d) {
      r.next[d] = std::min(std::max(r.next[d], clamp_lo[d]), clamp_hi[d]);
      ok = ok && r.next[d] >= lo[d] && r.next[d] <= hi[d];
    }
    return ok ? ArcVerdict::admissible : ArcVerdict::inadmissible;
  }
};

/// The admission rule of an arc with no bounds: feasible and finite (`simulate`).
template <std::size_t N>
Admission<N> unbounded_admission() noexcept {
  constexpr double inf = std::numeric_limits<double>::infinity();
  Admission<N> a;
  for (std::size_t d = 0; d < N; ++d) a.lo[d] = a.clamp_lo[d] = -inf, a.hi[d] = a.clamp_hi[d] = inf;
  return a;
}

/// The admission rule of the arcs of stage k (into the bounds of stage k+1).
template <class M>
Admission<M::state_dim> admission_into(const Problem<M>& p, std::size_t k, OutOfGrid oog) {
  constexpr std::size_t N = M::state_dim;
  constexpr double inf = std::numeric_limits<double>::infinity();
  const Box<N> nxt = p.bounds_at(k + 1);
  const State<N> slack = bound_slack(p.states);
  Admission<N> a;
  for (std::size_t d = 0; d < N; ++d) {
    a.lo[d] = nxt.lo[d] - slack[d];
    a.hi[d] = nxt.hi[d] + slack[d];
    const bool clamp = oog == OutOfGrid::clamp;
    a.clamp_lo[d] = clamp ? p.states.axis(d).lo() : -inf;
    a.clamp_hi[d] = clamp ? p.states.axis(d).hi() : inf;
  }
  return a;
}

/// The contract breach of a model that returned a non-finite result for a feasible arc.
[[noreturn]] inline void fail_non_finite(const std::string& where, double cost,
                                         const std::string& next, const std::string& also = "") {
  throw RuntimeFailure(message(where, "a finite cost and next state for a feasible point",
                               std::string("cost = ") + num(cost) + ", next = " + next + also,
                               "return feasible = false where the model is undefined (e.g. "
                               "outside its maps)"));
}

}  // namespace dpems::detail
