#pragma once
/// \file grid.hpp
/// Grid axes (uniform with O(1) lookup, or arbitrary strictly increasing breakpoints), the
/// N-dimensional tensor-product state grid and the M-dimensional control grid.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "dpems/error.hpp"

namespace dpems {

/// A state vector of rank N (SI units as the model defines them).
template <std::size_t N>
using State = std::array<double, N>;

/// A control vector of rank M.
template <std::size_t M>
using Control = std::array<double, M>;

/// One grid axis: a strictly increasing list of breakpoints. Uniformly spaced axes (made with
/// `uniform`, or breakpoints that happen to be equally spaced to 1e-12 relative) use an O(1) cell
/// lookup; others use a binary search.
class Axis {
 public:
  /// Cell of a continuous coordinate: the lower breakpoint index and the weight of the upper one.
  struct Cell {
    std::size_t index;  ///< lower breakpoint, in [0, size()-2] (0 for a one-point axis)
    double weight;      ///< in [0, 1] for points inside the axis range
  };

  Axis() = default;

  /// `n` equally spaced points from `lo` to `hi` inclusive. Requires finite lo < hi and n >= 2,
  /// or n == 1 with lo == hi (a fixed value, allowed for control axes).
  static Axis uniform(double lo, double hi, std::size_t n) {
    if (!std::isfinite(lo) || !std::isfinite(hi))
      detail::fail_input("Axis::uniform", "finite bounds",
                         std::string("[") + detail::num(lo) + ", " + detail::num(hi) + "]",
                         "pass the physical range of the variable");
    if (n == 0)
      detail::fail_input("Axis::uniform", "at least 1 point", "0 points",
                         "use n >= 2 for a state axis");
    if (n == 1) {
      if (lo != hi)
        detail::fail_input("Axis::uniform",
                           std::string("at least 2 points to span [") + detail::num(lo) + ", " +
                               detail::num(hi) + "] (one point only where lo == hi)",
                           "n = 1",
                           "use n >= 2; a state axis needs at least 2 points, and a one-point "
                           "axis (lo == hi) suits a control held fixed");
      return Axis(std::vector<double>{lo});
    }
    if (!(lo < hi))
      detail::fail_input("Axis::uniform", "lo < hi",
                         std::string("lo = ") + detail::num(lo) + ", hi = " + detail::num(hi),
                         "swap the bounds");
    if (!std::isfinite(hi - lo))
      detail::fail_input(
          "Axis::uniform", "a range hi - lo that is a finite double",
          std::string("[") + detail::num(lo) + ", " + detail::num(hi) + "], whose width overflows",
          "rescale the variable (e.g. other units)");
    std::vector<double> p(n);
    const double step = (hi - lo) / static_cast<double>(n - 1);
    for (std::size_t i = 0; i < n; ++i) p[i] = lo + step * static_cast<double>(i);
    p[n - 1] = hi;  // exact end point despite rounding
    Axis a(std::move(p));
    return a;
  }

  /// Uniform axis with a given step: lo, lo+step, ..., hi (hi - lo must be a multiple of step to
  /// 1e-9 relative).
  static Axis with_step(double lo, double hi, double step) {
    if (!(step > 0) || !std::isfinite(step))
      detail::fail_input("Axis::with_step", "a positive finite step", detail::num(step),
                         "pass the grid spacing, e.g. 0.001 for SOC");
    const double n_real = (hi - lo) / step;
    const double n_round = std::round(n_real);
    if (!(n_round >= 0 && n_round < 1e12))
      detail::fail_input("Axis::with_step", "lo <= hi and fewer than 1e12 steps",
                         std::string("(hi - lo)/step = ") + detail::num(n_real),
                         "check lo, hi and step");
    if (!(std::abs(n_real - n_round) <= 1e-9 * std::max(1.0, n_round)))
      detail::fail_input("Axis::with_step", "(hi - lo) to be a whole multiple of step",
                         std::string("(hi - lo)/step = ") + detail::num(n_real),
                         "adjust hi or step, or use Axis::uniform(lo, hi, n)");
    return uniform(lo, hi, static_cast<std::size_t>(n_round) + 1);
  }

  /// Arbitrary breakpoints, strictly increasing and finite.
  static Axis breakpoints(std::vector<double> pts) { return Axis(std::move(pts)); }

  /// Number of breakpoints.
  std::size_t size() const noexcept { return points_.size(); }
  /// Breakpoint i (0 <= i < size()).
  double operator[](std::size_t i) const noexcept { return points_[i]; }
  /// All breakpoints, increasing.
  const std::vector<double>& points() const noexcept { return points_; }
  /// The first (smallest) breakpoint.
  double lo() const noexcept { return points_.front(); }
  /// The last (largest) breakpoint.
  double hi() const noexcept { return points_.back(); }
  /// True for equally spaced breakpoints (O(1) cell look-up).
  bool is_uniform() const noexcept { return uniform_; }
  /// Spacing of a uniform axis (0 for a one-point axis, meaningless for non-uniform axes).
  double step() const noexcept { return step_; }
  /// 1 / step() of a uniform axis.
  double inv_step() const noexcept { return inv_step_; }

  /// True when lo() <= x <= hi().
  bool contains(double x) const noexcept { return x >= lo() && x <= hi(); }

  /// Cell of x. Points outside the range are extrapolated from the first/last cell
  /// (weight < 0 or > 1); callers that must not extrapolate check `contains` first.
  Cell locate(double x) const noexcept {
    const std::size_t n = points_.size();
    if (n == 1) return {0, 0.0};
    if (uniform_) {
      const double t = (x - points_[0]) * inv_step_;
      // NaN (from x = NaN) takes cell 0 with weight NaN: interpolation then gives NaN, never an
      // out-of-range cast (std::clamp passes NaN through, and casting NaN is undefined)
      const double fl = t >= 0 ? std::min(std::floor(t), static_cast<double>(n - 2)) : 0.0;
      const auto i = static_cast<std::size_t>(fl);
      return {i, t - fl};
    }
    // upper_bound over the interior breakpoints gives the cell whose upper end is > x.
    const auto it = std::upper_bound(points_.begin() + 1, points_.end() - 1, x);
    const auto i = static_cast<std::size_t>(it - points_.begin()) - 1;
    return {i, (x - points_[i]) / (points_[i + 1] - points_[i])};
  }

  /// Index of the breakpoint nearest to x (ties go to the lower one).
  std::size_t nearest(double x) const noexcept {
    const Cell c = locate(x);
    if (size() == 1) return 0;
    return c.weight > 0.5 ? c.index + 1 : c.index;
  }

 private:
  explicit Axis(std::vector<double> pts) : points_(std::move(pts)) {
    if (points_.empty())
      detail::fail_input("Axis", "at least one breakpoint", "an empty list",
                         "pass the grid points of the variable");
    for (std::size_t i = 0; i < points_.size(); ++i) {
      if (!std::isfinite(points_[i]))
        detail::fail_input("Axis", "finite breakpoints",
                           detail::num(points_[i]) + " at index " + detail::num(i),
                           "remove NaN/inf entries");
      if (i > 0 && !(points_[i] > points_[i - 1]))
        detail::fail_input("Axis", "strictly increasing breakpoints",
                           detail::num(points_[i - 1]) + " then " + detail::num(points_[i]) +
                               " at index " + detail::num(i),
                           "sort the breakpoints and remove duplicates");
    }
    const std::size_t n = points_.size();
    if (n >= 2) {
      // the range and every spacing must be normal doubles: a range that overflows (-1e308 to
      // 1e308) or a spacing below 2.2e-308 (0 to 1e-310) has no finite 1/step for the lookup
      const double range = points_[n - 1] - points_[0];
      if (!std::isfinite(range))
        detail::fail_input("Axis", "a range hi - lo that is a finite double",
                           std::string("[") + detail::num(points_[0]) + ", " +
                               detail::num(points_[n - 1]) + "], whose width overflows",
                           "rescale the variable (e.g. other units)");
      for (std::size_t i = 1; i < n; ++i)
        if (!(points_[i] - points_[i - 1] >= std::numeric_limits<double>::min()))
          detail::fail_input("Axis",
                             std::string("breakpoints at least ") +
                                 detail::num(std::numeric_limits<double>::min()) +
                                 " apart (the smallest normal double)",
                             std::string("a spacing of ") +
                                 detail::num(points_[i] - points_[i - 1]) + " at index " +
                                 detail::num(i),
                             "rescale the variable (e.g. other units)");
      step_ = (points_[n - 1] - points_[0]) / static_cast<double>(n - 1);
      inv_step_ = 1.0 / step_;
      uniform_ = true;
      for (std::size_t i = 1; i < n && uniform_; ++i) {
        const double expect = points_[0] + step_ * static_cast<double>(i);
        uniform_ = std::abs(points_[i] - expect) <=
                   1e-12 * std::max(1.0, std::abs(expect)) + 1e-12 * (points_[n - 1] - points_[0]);
      }
    } else {
      uniform_ = true;
    }
  }

  std::vector<double> points_;
  double step_ = 0.0;
  double inv_step_ = 0.0;
  bool uniform_ = true;
};

/// Tensor-product grid of rank N over `Axis` objects. Axis 0 is the contiguous (fastest) one in
/// every table of the engine.
template <std::size_t N>
class Grid {
  static_assert(N >= 1, "dpems::Grid: the rank must be at least 1");

 public:
  Grid() = default;
  /// Builds the grid from one axis per dimension.
  explicit Grid(std::array<Axis, N> axes) : axes_(std::move(axes)) { init(); }
  /// Builds the grid from N axes given one by one: `Grid<2>(Axis::uniform(...), ...)`.
  template <class... A>
  requires(sizeof...(A) == N &&
           (std::is_same_v<std::decay_t<A>, Axis> && ...)) explicit Grid(A&&... axes)
      : axes_{std::forward<A>(axes)...} {
    init();
  }

  /// Number of dimensions N.
  static constexpr std::size_t rank() noexcept { return N; }
  /// Axis i (0 <= i < N).
  const Axis& axis(std::size_t i) const noexcept { return axes_[i]; }
  /// All axes.
  const std::array<Axis, N>& axes() const noexcept { return axes_; }
  /// Number of grid points (the product of the extents).
  std::size_t size() const noexcept { return size_; }
  /// Number of points on axis i.
  std::size_t extent(std::size_t i) const noexcept { return axes_[i].size(); }
  /// Distance in the flat index between neighbours along axis i (axis 0: 1).
  std::size_t stride(std::size_t i) const noexcept { return strides_[i]; }
  /// All strides.
  const std::array<std::size_t, N>& strides() const noexcept { return strides_; }

  /// Multi-index of a flat index (axis 0 fastest).
  std::array<std::size_t, N> unflatten(std::size_t flat) const noexcept {
    std::array<std::size_t, N> idx{};
    for (std::size_t i = 0; i < N; ++i) {
      idx[i] = flat % axes_[i].size();
      flat /= axes_[i].size();
    }
    return idx;
  }
  /// Flat index of a multi-index.
  std::size_t flatten(const std::array<std::size_t, N>& idx) const noexcept {
    std::size_t f = 0;
    for (std::size_t i = 0; i < N; ++i) f += idx[i] * strides_[i];
    return f;
  }
  /// Coordinates of the grid point with the given flat index.
  State<N> point(std::size_t flat) const noexcept {
    State<N> x{};
    for (std::size_t i = 0; i < N; ++i) {
      x[i] = axes_[i][flat % axes_[i].size()];
      flat /= axes_[i].size();
    }
    return x;
  }
  /// True when x lies inside the grid's bounding box.
  bool contains(const State<N>& x) const noexcept {
    for (std::size_t i = 0; i < N; ++i)
      if (!axes_[i].contains(x[i])) return false;
    return true;
  }

 private:
  void init() {
    std::size_t s = 1;
    for (std::size_t i = 0; i < N; ++i) {
      if (axes_[i].size() == 0)
        detail::fail_input("Grid", std::string("a non-empty axis ") + std::to_string(i),
                           "an empty axis", "build axes with Axis::uniform or Axis::breakpoints");
      strides_[i] = s;
      const std::size_t n = axes_[i].size();
      if (s > std::numeric_limits<std::size_t>::max() / n)
        detail::fail_input("Grid", "a point count that fits in std::size_t", "an overflow",
                           "reduce the number of grid points");
      s *= n;
    }
    size_ = s;
  }

  std::array<Axis, N> axes_{};
  std::array<std::size_t, N> strides_{};
  std::size_t size_ = 0;
};

/// Deduces the rank from the number of axes: `Grid(Axis::uniform(...), Axis::uniform(...))`.
template <class... A>
Grid(A...) -> Grid<sizeof...(A)>;

/// Tensor-product control grid of rank M. An axis may be marked discrete (e.g. a gear index): the
/// forward simulation never interpolates along it but takes the value of the nearest grid point.
template <std::size_t M>
class ControlGrid {
  static_assert(M >= 1, "dpems::ControlGrid: the rank must be at least 1");

 public:
  ControlGrid() = default;
  /// Builds the grid from one axis per control; `discrete[i]` marks axis i as discrete.
  explicit ControlGrid(std::array<Axis, M> axes, std::array<bool, M> discrete = {})
      : grid_(std::move(axes)), discrete_(discrete) {
    for (std::size_t i = 0; i < M; ++i)
      if (grid_.axis(i).size() == 0)
        detail::fail_input("ControlGrid", "non-empty control axes", "an empty axis",
                           "give every control axis at least one value");
  }
  /// Builds the grid from M axes given one by one (none discrete).
  template <class... A>
  requires(sizeof...(A) == M &&
           (std::is_same_v<std::decay_t<A>, Axis> && ...)) explicit ControlGrid(A&&... axes)
      : grid_(std::array<Axis, M>{std::forward<A>(axes)...}) {}

  /// Number of controls M.
  static constexpr std::size_t rank() noexcept { return M; }
  /// Number of control combinations (the product of the axis sizes).
  std::size_t size() const noexcept { return grid_.size(); }
  /// Axis i of the controls.
  const Axis& axis(std::size_t i) const noexcept { return grid_.axis(i); }
  /// True when axis i is discrete (never interpolated in the forward pass).
  bool is_discrete(std::size_t i) const noexcept { return discrete_[i]; }
  /// The discrete flags of every axis.
  const std::array<bool, M>& discrete() const noexcept { return discrete_; }
  /// Marks axis i as discrete; returns *this for chaining.
  ControlGrid& set_discrete(std::size_t i, bool d = true) {
    discrete_.at(i) = d;
    return *this;
  }
  /// Control values of the flat control index c (axis 0 fastest).
  Control<M> control(std::size_t c) const noexcept { return grid_.point(c); }
  /// The controls as a grid (flat index c = control(c)).
  const Grid<M>& grid() const noexcept { return grid_; }

 private:
  Grid<M> grid_{};
  std::array<bool, M> discrete_{};
};

/// Deduces the rank from the number of axes.
template <class... A>
ControlGrid(A...) -> ControlGrid<sizeof...(A)>;

}  // namespace dpems
