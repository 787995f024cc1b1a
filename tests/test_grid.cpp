// Grids, axes and interpolation against hand calculations.

#include <catch2/catch.hpp>

#include <dpems/dpems.hpp>

using dpems::Axis;

TEST_CASE("uniform axis: points, O(1) cell lookup and nearest", "[grid]") {
  const Axis a = Axis::uniform(0.4, 0.7, 61);
  CHECK(a.size() == 61);
  CHECK(a.is_uniform());
  CHECK(a.lo() == 0.4);
  CHECK(a.hi() == 0.7);
  CHECK(a[30] == Approx(0.55).margin(1e-15));
  const auto c = a.locate(0.5525);
  CHECK(c.index == 30);
  CHECK(c.weight == Approx(0.5).margin(1e-9));
  CHECK(a.locate(0.7).index == 59);  // the last point belongs to the last cell
  CHECK(a.locate(0.7).weight == Approx(1.0));
  CHECK(a.nearest(0.5526) == 31);
  CHECK(Axis::with_step(0, 1, 0.25).size() == 5);
}

TEST_CASE("breakpoint axis: binary search and uniform detection", "[grid]") {
  const Axis b = Axis::breakpoints({0.0, 1.0, 3.0, 7.0});
  CHECK_FALSE(b.is_uniform());
  CHECK(b.locate(2.0).index == 1);
  CHECK(b.locate(2.0).weight == Approx(0.5));
  CHECK(b.locate(7.0).index == 2);
  CHECK(b.locate(7.0).weight == Approx(1.0));
  CHECK(b.locate(0.0).index == 0);
  CHECK(Axis::breakpoints({0.0, 0.5, 1.0}).is_uniform());
}

TEST_CASE("grid: strides, flat indices and points (axis 0 fastest)", "[grid]") {
  const dpems::Grid<3> g(Axis::uniform(0, 1, 3), Axis::uniform(0, 2, 5), Axis::uniform(-1, 1, 2));
  CHECK(g.size() == 30);
  CHECK(g.stride(0) == 1);
  CHECK(g.stride(1) == 3);
  CHECK(g.stride(2) == 15);
  const std::array<std::size_t, 3> idx{2, 3, 1};
  const std::size_t f = g.flatten(idx);
  CHECK(f == 2 + 9 + 15);
  CHECK(g.unflatten(f) == idx);
  const auto x = g.point(f);
  CHECK(x[0] == 1.0);
  CHECK(x[1] == 1.5);
  CHECK(x[2] == 1.0);
}

TEST_CASE("multilinear interpolation reproduces multilinear functions exactly", "[interp]") {
  const dpems::Grid<2> g(Axis::uniform(0, 1, 5), Axis::breakpoints({0.0, 0.3, 1.0, 2.0}));
  std::vector<double> t(g.size());
  auto f = [](double a, double b) { return 1.0 + 2.0 * a - 3.0 * b + 0.5 * a * b; };
  for (std::size_t q = 0; q < g.size(); ++q) {
    const auto x = g.point(q);
    t[q] = f(x[0], x[1]);
  }
  for (double a : {0.0, 0.13, 0.5, 0.99, 1.0})
    for (double b : {0.0, 0.2, 0.31, 1.7, 2.0})
      CHECK(dpems::interpolate(g, t.data(), {a, b}) == Approx(f(a, b)).margin(1e-12));
  // hand value between points of a 1-D table
  const dpems::Grid<1> h(Axis::breakpoints({0.0, 0.2, 0.4}));
  const std::vector<double> v{230, 240, 245};
  CHECK(dpems::interpolate(h, v.data(), {0.3}) == Approx(242.5));
  // clamped outside
  CHECK(dpems::interpolate(h, v.data(), {-1.0}) == Approx(230));
}

TEST_CASE("control grid with a discrete axis", "[grid]") {
  dpems::ControlGrid<2> cg(Axis::uniform(-1, 1, 3), Axis::breakpoints({1, 2, 3, 4, 5}));
  cg.set_discrete(1);
  CHECK(cg.size() == 15);
  CHECK(cg.is_discrete(1));
  CHECK_FALSE(cg.is_discrete(0));
  const auto u = cg.control(4);
  CHECK(u[0] == 0.0);
  CHECK(u[1] == 2.0);
}

TEST_CASE("axis edge cases: overflowing range, subnormal spacing, NaN lookup (issue 13)",
          "[grid]") {
  using Catch::Matchers::Contains;
  // the width 2e308 overflows: a clear message, not "got nan at index 0"
  CHECK_THROWS_WITH(Axis::uniform(-1e308, 1e308, 3),
                    Contains("a range hi - lo that is a finite double") && Contains("overflows"));
  CHECK_THROWS_WITH(Axis::breakpoints({-1e308, 0.0, 1e308}), Contains("overflows"));
  // a subnormal spacing has no finite 1/step (UBSan float-cast-overflow in locate before)
  CHECK_THROWS_WITH(Axis::uniform(0, 1e-310, 5), Contains("smallest normal double"));
  CHECK_THROWS_WITH(Axis::breakpoints({0.0, 1e-310}), Contains("a spacing of"));
  CHECK_THROWS_WITH(Axis::with_step(1, 0, 0.25), Contains("lo <= hi"));
  CHECK(Axis::with_step(0, 0, 0.25).size() == 1);
  // locate(NaN) is defined: cell 0 with a NaN weight (NaN propagates through interpolation)
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const Axis& a : {Axis::uniform(0, 1, 11), Axis::breakpoints({0.0, 1.0, 3.0})}) {
    const auto c = a.locate(nan);
    CHECK(c.index <= a.size() - 2);
    CHECK(std::isnan(c.weight));
    CHECK(a.locate(std::numeric_limits<double>::infinity()).index == a.size() - 2);
    CHECK(a.locate(-std::numeric_limits<double>::infinity()).index == 0);
  }
  // normal tiny spacings still work
  CHECK(Axis::uniform(0, 1e-300, 3).locate(0.5e-300).weight == Approx(1.0));
}
