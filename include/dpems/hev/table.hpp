#pragma once
/// \file hev/table.hpp
/// 1-D and 2-D map interpolation for component maps (linear / bilinear). Each table states how
/// it treats arguments outside its breakpoints: extrapolate linearly, or clamp.

#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "dpems/error.hpp"
#include "dpems/grid.hpp"

namespace dpems::hev {

namespace detail {
/// Axis::breakpoints with `where` (the file and column) in its message instead of "Axis".
inline Axis named_axis(std::vector<double> x, const std::string& where) {
  try {
    return Axis::breakpoints(std::move(x));
  } catch (const InvalidInput& e) {
    std::string m = e.what();
    const std::string prefix = "dpems: Axis: ";
    if (m.rfind(prefix, 0) == 0) m = m.substr(prefix.size());
    throw InvalidInput("dpems: " + where + ": " + m);
  }
}
}  // namespace detail

/// y(x) by linear interpolation over strictly increasing breakpoints. Uniform breakpoints use
/// an O(1) lookup.
class Table1D {
 public:
  Table1D() = default;
  /// `name` appears in error messages.
  Table1D(std::vector<double> x, std::vector<double> y, const std::string& name = "table")
      : axis_(make_axis(std::move(x), name)), y_(std::move(y)) {
    if (y_.size() != axis_.size())
      dpems::detail::fail_input(name, std::to_string(axis_.size()) + " values (one per breakpoint)",
                                std::to_string(y_.size()), "give one value per breakpoint");
    for (std::size_t i = 0; i < y_.size(); ++i)
      if (!std::isfinite(y_[i]))
        dpems::detail::fail_input(name, "finite values",
                                  dpems::detail::num(y_[i]) + " at index " + std::to_string(i),
                                  "replace NaN/inf entries");
  }

  /// Linear interpolation; outside the breakpoints the first/last segment is extended.
  double operator()(double x) const noexcept {
    const Axis::Cell c = axis_.locate(x);
    return y_[c.index] + c.weight * (y_[c.index + 1] - y_[c.index]);
  }
  /// Linear interpolation with x clamped to the breakpoint range.
  double clamped(double x) const noexcept {
    return (*this)(x < axis_.lo() ? axis_.lo() : (x > axis_.hi() ? axis_.hi() : x));
  }
  /// The breakpoints.
  const Axis& axis() const noexcept { return axis_; }
  /// The values, one per breakpoint.
  const std::vector<double>& values() const noexcept { return y_; }
  /// First breakpoint.
  double x_min() const noexcept { return axis_.lo(); }
  /// Last breakpoint.
  double x_max() const noexcept { return axis_.hi(); }

 private:
  static Axis make_axis(std::vector<double> x, const std::string& name) {
    using detail::named_axis;
    if (x.size() < 2)
      dpems::detail::fail_input(name, "at least 2 breakpoints", std::to_string(x.size()),
                                "a table needs two points to interpolate");
    return named_axis(std::move(x), name + " breakpoints");
  }
  Axis axis_;
  std::vector<double> y_;
};

/// z(x, y) by bilinear interpolation on a rectangular grid; values row-major (x outer).
class Table2D {
 public:
  Table2D() = default;
  /// A map over breakpoints x (first axis) and y (second), z row-major (x outer); `name` appears in
  /// messages.
  Table2D(std::vector<double> x, std::vector<double> y, std::vector<double> z,
          const std::string& name = "map")
      : x_(make_axis(std::move(x), name, "first")),
        y_(make_axis(std::move(y), name, "second")),
        z_(std::move(z)) {
    if (x_.size() < 2 || y_.size() < 2)
      dpems::detail::fail_input(name, "at least 2 breakpoints on each axis",
                                std::to_string(x_.size()) + " x " + std::to_string(y_.size()),
                                "a map needs two points per axis to interpolate");
    if (z_.size() != x_.size() * y_.size())
      dpems::detail::fail_input(name, std::to_string(x_.size() * y_.size()) + " values",
                                std::to_string(z_.size()), "give one value per (x, y) pair");
    for (std::size_t i = 0; i < z_.size(); ++i)
      if (!std::isfinite(z_[i]))
        dpems::detail::fail_input(name, "finite values",
                                  dpems::detail::num(z_[i]) + " at index " + std::to_string(i),
                                  "replace NaN/inf entries");
  }
  /// True when (x, y) lies inside the map's breakpoint ranges.
  bool contains(double x, double y) const noexcept { return x_.contains(x) && y_.contains(y); }
  /// Bilinear interpolation (extrapolates outside; check `contains` where that is not wanted).
  double operator()(double x, double y) const noexcept {
    const Axis::Cell cx = x_.locate(x), cy = y_.locate(y);
    const std::size_t n = y_.size();
    const double* r0 = z_.data() + cx.index * n + cy.index;
    const double* r1 = r0 + n;
    const double a = r0[0] + cy.weight * (r0[1] - r0[0]);
    const double b = r1[0] + cy.weight * (r1[1] - r1[0]);
    return a + cx.weight * (b - a);
  }
  /// Bilinear interpolation with both arguments clamped to the map.
  double clamped(double x, double y) const noexcept {
    x = x < x_.lo() ? x_.lo() : (x > x_.hi() ? x_.hi() : x);
    y = y < y_.lo() ? y_.lo() : (y > y_.hi() ? y_.hi() : y);
    return (*this)(x, y);
  }
  /// First-axis breakpoints.
  const Axis& x_axis() const noexcept { return x_; }
  /// Second-axis breakpoints.
  const Axis& y_axis() const noexcept { return y_; }

 private:
  static Axis make_axis(std::vector<double> v, const std::string& name, const char* which) {
    return detail::named_axis(std::move(v), name + " " + which + "-axis breakpoints");
  }
  Axis x_, y_;
  std::vector<double> z_;
};

}  // namespace dpems::hev
