// dpems::simd: the batch number type and the SIMD-ready tables against the scalar (double)
// instantiation of the same code, lane by lane, at the x86-64 baseline and inside functions
// compiled for AVX2 and AVX-512 by target attributes (the way the engine's kernels run models).

#include <catch2/catch.hpp>

#include <dpems/hev/table.hpp>
#include <dpems/simd.hpp>

#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <vector>

namespace ds = dpems::simd;
using dpems::Axis;

namespace {

constexpr double nan_v = std::numeric_limits<double>::quiet_NaN();
constexpr double inf_v = std::numeric_limits<double>::infinity();

/// Same value, or both NaN (NaN != NaN).
bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

/// Arguments of the tables: inside, on breakpoints, out of the table on both sides, NaN, inf,
/// signed zero (a multiple of 8 entries).
std::vector<double> table_arguments(double lo, double hi) {
  std::vector<double> v = {lo,         hi,         0.5 * (lo + hi), lo - 1.0,   hi + 1.0,
                           nan_v,      inf_v,      -inf_v,          -0.0,       0.0,
                           lo - 1e300, hi + 1e300, 1e-310,          lo + 1e-12, hi - 1e-12};
  for (int i = 0; v.size() % 8 != 0 || i < 41; ++i)
    v.push_back(lo - 0.1 * (hi - lo) +
                1.2 * (hi - lo) * (i * 0.6180339887 - std::floor(i * 0.6180339887)));
  return v;
}

/// The tables of the tests: an OCV-like curve over SOC and an efficiency-like map.
struct Tables {
  ds::UniformTable1D ocv;
  ds::UniformTable2D eff;
  dpems::hev::Table1D ocv_ref;
  dpems::hev::Table2D eff_ref;
};

Tables make_tables() {
  const Axis soc = Axis::uniform(0.0, 1.0, 21);
  const Axis speed = Axis::uniform(0.0, 600.0, 13), torque = Axis::uniform(-200.0, 200.0, 9);
  std::vector<double> y(soc.size()), z(speed.size() * torque.size());
  for (std::size_t i = 0; i < y.size(); ++i)
    y[i] = 3.2 + 0.9 * soc[i] - 0.3 * std::exp(-20 * soc[i]);
  for (std::size_t i = 0; i < speed.size(); ++i)
    for (std::size_t j = 0; j < torque.size(); ++j)
      z[i * torque.size() + j] = 0.7 + 0.2 * std::sin(0.01 * speed[i]) * std::cos(0.01 * torque[j]);
  std::vector<double> sx(soc.size()), wx(speed.size()), tx(torque.size());
  for (std::size_t i = 0; i < sx.size(); ++i) sx[i] = soc[i];
  for (std::size_t i = 0; i < wx.size(); ++i) wx[i] = speed[i];
  for (std::size_t i = 0; i < tx.size(); ++i) tx[i] = torque[i];
  return {ds::UniformTable1D(soc, y, "ocv"), ds::UniformTable2D(speed, torque, z, "eff"),
          dpems::hev::Table1D(sx, y, "ocv"), dpems::hev::Table2D(wx, tx, z, "eff")};
}

/// A model step written once over its number type: flops, a square root, an exponential,
/// min/max, selects, a condition of two comparisons, a 1-D and a 2-D look-up (the form of the
/// header's example).
template <class T>
DPEMS_SIMD_INLINE T battery_current(const Tables& t, const T& soc, const T& P, const T& speed) {
  const T V = t.ocv.clamped(soc);
  const T eta = t.eff.clamped(speed, P * 1e-3);
  const T R = ds::select(P > 0.0, T(0.10), T(0.12)) * ds::exp(0.3 - 0.6 * soc);
  const T Pm = ds::select(P > 0.0, P / eta, P * eta);
  const T disc = V * V - 4.0 * R * Pm;
  const T I = (V - ds::sqrt(ds::max(disc, 0.0))) / (2.0 * R);
  return ds::select((disc >= 0.0) && (I > -150.0), ds::min(I, 200.0), 1e9);
}

/// Inputs of the model (a multiple of 8), with NaN and out-of-table entries.
struct Inputs {
  std::vector<double> soc, P, speed;
};

Inputs make_inputs() {
  Inputs in;
  for (int i = 0; i < 256; ++i) {
    in.soc.push_back(-0.1 + 1.2 * i / 255.0);
    in.P.push_back(-60.0 + 120.0 * ((i * 37) % 256) / 255.0);
    in.speed.push_back(-50.0 + 700.0 * ((i * 11) % 256) / 255.0);
  }
  in.soc[5] = nan_v;
  in.P[9] = nan_v;
  in.speed[17] = inf_v;
  in.soc[30] = -inf_v;
  return in;
}

/// Model, 1-D and 2-D tables for W lanes at a time, each output beside its scalar evaluation
/// in the same function (so that both are compiled for the same instruction set).
struct Outputs {
  std::vector<double> batch, scalar;
};

template <std::size_t W>
DPEMS_SIMD_INLINE void evaluate(const Tables& t, const Inputs& in, Outputs& model, Outputs& table1,
                                Outputs& table2) {
  using B = ds::batch<W>;
  const std::size_t n = in.soc.size();
  for (auto* o : {&model, &table1, &table2}) {
    o->batch.assign(n, 0.0);
    o->scalar.assign(n, 0.0);
  }
  for (std::size_t k = 0; k < n; k += W) {
    const B s = B::load(&in.soc[k]), p = B::load(&in.P[k]), v = B::load(&in.speed[k]);
    battery_current(t, s, p, v).store(&model.batch[k]);
    t.ocv(s).store(&table1.batch[k]);
    t.eff(v, p).store(&table2.batch[k]);
  }
  for (std::size_t k = 0; k < n; ++k) {
    model.scalar[k] = battery_current(t, in.soc[k], in.P[k], in.speed[k]);
    table1.scalar[k] = t.ocv(in.soc[k]);
    table2.scalar[k] = t.eff(in.speed[k], in.P[k]);
  }
}

[[gnu::noinline]] void evaluate_baseline(const Tables& t, const Inputs& in, Outputs& m, Outputs& a,
                                         Outputs& b) {
  evaluate<2>(t, in, m, a, b);
}
/// W lanes compiled for the baseline (on x86-64 SSE2, on AArch64 NEON): the batch lowers to
/// several vectors of the target's width.
template <std::size_t W>
[[gnu::noinline]] void evaluate_baseline_wide(const Tables& t, const Inputs& in, Outputs& m,
                                              Outputs& a, Outputs& b) {
  evaluate<W>(t, in, m, a, b);
}

#if defined(__x86_64__)
[[gnu::target("avx2,fma"), gnu::noinline]] void evaluate_avx2(const Tables& t, const Inputs& in,
                                                              Outputs& m, Outputs& a, Outputs& b) {
  evaluate<4>(t, in, m, a, b);
}
[[gnu::target("avx512f,avx512dq"), gnu::noinline]] void evaluate_avx512(const Tables& t,
                                                                        const Inputs& in,
                                                                        Outputs& m, Outputs& a,
                                                                        Outputs& b) {
  evaluate<8>(t, in, m, a, b);
}

/// Not inlined, compiled for the baseline: the batch crosses from AVX2 code by reference (its
/// copy constructor is user-provided), so the lanes arrive intact.
[[gnu::noinline]] double lane_sum(ds::batch<4> b) { return b[0] + 2 * b[1] + 4 * b[2] + 8 * b[3]; }
[[gnu::target("avx2,fma"), gnu::noinline]] double call_out_of_line_avx2() {
  const double v[4] = {1, 2, 3, 4};
  return lane_sum(ds::batch<4>::load(v) * 2.0);
}
#endif

/// Checks the batch results lane by lane against the scalar evaluation of the same function
/// and against the baseline scalar evaluation: exactly, as this file is compiled with
/// -ffp-contract=off (with contraction GCC fuses the scalar and the batch code differently in
/// AVX2 and AVX-512 functions: differences of a few ulp).
void check_outputs(const Outputs& o, const Outputs& baseline) {
  int same_here = 0, same_baseline = 0;
  for (std::size_t i = 0; i < o.batch.size(); ++i) {
    same_here += same(o.batch[i], o.scalar[i]);
    same_baseline += same(o.batch[i], baseline.scalar[i]);
  }
  CHECK(same_here == static_cast<int>(o.batch.size()));
  CHECK(same_baseline == static_cast<int>(o.batch.size()));
}

}  // namespace

TEMPLATE_TEST_CASE_SIG("batch arithmetic equals double arithmetic lane by lane", "[simd]",
                       ((std::size_t W), W), 2, 4, 8) {
  using B = ds::batch<W>;
  static_assert(B::size == W && ds::lanes_v<B> == W && ds::lanes_v<double> == 1);
  static_assert(ds::is_batch_v<B> && !ds::is_batch_v<double>);
  const std::vector<double> xs = {1.5, -2.25, 0.0,  -0.0,  nan_v, inf_v, -inf_v, 1e-310,
                                  3.0, 7.0,   -1.0, 1e300, 2.0,   -5.5,  0.125,  4.0};
  const std::vector<double> ys = {-0.5, 3.0,  -0.0,  0.0,    1.0, -inf_v, nan_v,  2.0,
                                  3.0,  -7.0, nan_v, 1e-300, 2.0, 0.0,    -0.125, 16.0};
  for (std::size_t k = 0; k + W <= xs.size(); k += W) {
    const B a = B::load(&xs[k]), b = B::load(&ys[k]);
    const B sum = a + b, diff = a - b, prod = a * b, quot = a / b, neg = -a;
    B acc = a;
    acc += b;
    acc *= 2.0;
    acc -= 1.0;
    acc /= b;
    const B mn = ds::min(a, b), mx = ds::max(a, b), ab = ds::abs(a), rt = ds::sqrt(ab);
    const B fl = ds::floor(a), sel = ds::select(a < b, a, 0.5 * b), ex = ds::exp(a);
    const auto lt = a<b, le = a <= b, gt = a> b, ge = a >= b, eq = a == b, ne = a != b;
    for (std::size_t i = 0; i < W; ++i) {
      const double x = xs[k + i], y = ys[k + i];
      INFO("x = " << x << ", y = " << y);
      CHECK(same(sum[i], x + y));
      CHECK(same(diff[i], x - y));
      CHECK(same(prod[i], x * y));
      CHECK(same(quot[i], x / y));
      CHECK(same(neg[i], -x));
      CHECK(same(acc[i], ((x + y) * 2.0 - 1.0) / y));
      CHECK(same(mn[i], ds::min(x, y)));
      CHECK(same(mn[i], std::min(x, y)));
      CHECK(same(mx[i], std::max(x, y)));
      CHECK(same(ab[i], std::fabs(x)));
      CHECK(std::signbit(ab[i]) == false);
      CHECK(same(rt[i], std::sqrt(std::fabs(x))));
      CHECK(same(fl[i], std::floor(x)));
      CHECK(same(sel[i], ds::select(x < y, x, 0.5 * y)));
      CHECK(same(ex[i], ds::exp(x)));
      CHECK(lt[i] == (x < y));
      CHECK(le[i] == (x <= y));
      CHECK(gt[i] == (x > y));
      CHECK(ge[i] == (x >= y));
      CHECK(eq[i] == (x == y));
      CHECK(ne[i] == (x != y));
      CHECK((lt | eq)[i] == (x < y || x == y));
      CHECK((lt & le)[i] == (x < y));
      CHECK((lt ^ le)[i] == (x == y));
      CHECK((!lt)[i] == !(x < y));
      CHECK((lt && le)[i] == ((x < y) && (x <= y)));
      CHECK((lt || eq)[i] == ((x < y) || (x == y)));
      CHECK((gt && ne && ge)[i] == (x > y));
    }
    CHECK(ds::any(ne) == (ds::any(lt) || ds::any(gt) || ds::any(!(lt | gt | eq))));
    CHECK(ds::all((ab >= 0.0) | (ab != ab)));
    CHECK_FALSE(ds::any(typename B::mask_type(false)));
    CHECK(ds::all(typename B::mask_type(true)));
  }
  B b(2.0);
  b.set(W - 1, 5.0);
  double out[8] = {};
  b.store(out);
  CHECK(out[0] == 2.0);
  CHECK(out[W - 1] == 5.0);
  CHECK(B()[0] == 0.0);
}

TEST_CASE("exp: within 5e-16 of std::exp for normal results, and its limits", "[simd]") {
  double worst = 0, at = 0;
  const int n = 1000000;
  for (int i = 0; i <= n; ++i) {
    const double x = -708.0 + (709.78 + 708.0) * i / n;
    const double e = std::exp(x), d = std::abs(ds::exp(x) - e) / e;
    if (d > worst) worst = d, at = x;
  }
  INFO("worst relative difference " << worst << " at x = " << at);
  CHECK(worst <= 5e-16);
  CHECK(ds::exp(0.0) == 1.0);
  CHECK(ds::exp(1.0) == Approx(std::exp(1.0)).epsilon(1e-15));
  CHECK(ds::exp(-745.2) == 0.0);
  CHECK(ds::exp(-1e300) == 0.0);
  CHECK(ds::exp(-inf_v) == 0.0);
  CHECK(ds::exp(-745.0) > 0.0);  // subnormal
  CHECK(ds::exp(709.79) == inf_v);
  CHECK(ds::exp(inf_v) == inf_v);
  CHECK(std::isnan(ds::exp(nan_v)));
  const double xs[8] = {-746.0, -700.0, -1.0, 0.0, 0.5, 700.0, 710.0, nan_v};
  const ds::batch<8> b = ds::exp(ds::batch<8>::load(xs));
  for (int i = 0; i < 8; ++i) CHECK(same(b[i], ds::exp(xs[i])));
}

TEST_CASE("tables: the scalar instantiation is hev::Table1D / Table2D on uniform axes", "[simd]") {
  const Tables t = make_tables();
  for (double x : table_arguments(0.0, 1.0)) {
    INFO("x = " << x);
    CHECK(same(t.ocv(x), t.ocv_ref(x)));
    CHECK(same(t.ocv.clamped(x), t.ocv_ref.clamped(x)));
  }
  for (double x : table_arguments(0.0, 600.0))
    for (double y : table_arguments(-200.0, 200.0)) {
      INFO("x = " << x << ", y = " << y);
      CHECK(same(t.eff(x, y), t.eff_ref(x, y)));
      CHECK(same(t.eff.clamped(x, y), t.eff_ref.clamped(x, y)));
    }
  CHECK(t.ocv.x_min() == 0.0);
  CHECK(t.ocv.x_max() == 1.0);
  CHECK(t.ocv.values().size() == 21);
  CHECK(t.eff.values().size() == 13 * 9);
  // at the ends: clamped holds the end values, extrapolation extends the end segments
  CHECK(t.ocv.clamped(-5.0) == t.ocv.values().front());
  CHECK(t.ocv.clamped(5.0) == t.ocv.values().back());
  CHECK(std::isnan(t.ocv(nan_v)));
  CHECK(std::isnan(t.eff.clamped(nan_v, 0.0)));
  CHECK(std::isnan(t.eff.clamped(0.0, nan_v)));
}

TEMPLATE_TEST_CASE_SIG("tables: batch look-ups equal the scalar ones lane by lane", "[simd]",
                       ((std::size_t W), W), 2, 4, 8) {
  using B = ds::batch<W>;
  const Tables t = make_tables();
  const std::vector<double> xs = table_arguments(0.0, 1.0);
  for (std::size_t k = 0; k + W <= xs.size(); k += W) {
    const B x = B::load(&xs[k]);
    const B e = t.ocv(x), c = t.ocv.clamped(x);
    for (std::size_t i = 0; i < W; ++i) {
      INFO("x = " << xs[k + i]);
      CHECK(same(e[i], t.ocv(xs[k + i])));
      CHECK(same(c[i], t.ocv.clamped(xs[k + i])));
    }
  }
  const std::vector<double> us = table_arguments(0.0, 600.0), vs = table_arguments(-200.0, 200.0);
  for (std::size_t j = 0; j < vs.size(); ++j)
    for (std::size_t k = 0; k + W <= us.size(); k += W) {
      const B x = B::load(&us[k]);
      const B y = B::load(&vs[(j + k) % (vs.size() - W + 1)]);
      const B e = t.eff(x, y), c = t.eff.clamped(x, y);
      for (std::size_t i = 0; i < W; ++i) {
        INFO("x = " << x[i] << ", y = " << y[i]);
        CHECK(same(e[i], t.eff(x[i], y[i])));
        CHECK(same(c[i], t.eff.clamped(x[i], y[i])));
      }
    }
}

TEST_CASE("tables: bad axes and values are rejected with the table's name", "[simd]") {
  using Catch::Matchers::Contains;
  const Axis u = Axis::uniform(0, 1, 3);
  CHECK_THROWS_WITH(ds::UniformTable1D(Axis::breakpoints({0.0, 1.0, 3.0}), {1, 2, 3}, "ocv"),
                    Contains("ocv breakpoints: expected uniform breakpoints"));
  CHECK_THROWS_WITH(ds::UniformTable1D(Axis::uniform(1, 1, 1), {1}, "ocv"),
                    Contains("expected at least 2 breakpoints"));
  CHECK_THROWS_WITH(ds::UniformTable1D(u, {1, 2}, "ocv"), Contains("ocv: expected 3 values"));
  CHECK_THROWS_WITH(ds::UniformTable1D(u, {1, nan_v, 3}, "ocv"),
                    Contains("expected finite values, got nan at index 1"));
  CHECK_THROWS_WITH(ds::UniformTable2D(u, u, {1, 2, 3}, "eff"), Contains("eff: expected 9 values"));
  CHECK_THROWS_AS(
      ds::UniformTable2D(u, Axis::breakpoints({0.0, 1.0, 3.0}), std::vector<double>(9, 1.0)),
      dpems::InvalidInput);
}

TEST_CASE("a model written once over T: baseline, AVX2 and AVX-512 batches", "[simd]") {
  const Tables t = make_tables();
  const Inputs in = make_inputs();
  Outputs model, table1, table2;
  evaluate_baseline(t, in, model, table1, table2);
  // at the baseline (SSE2, no fused multiply-add) every lane equals the scalar evaluation
  for (const Outputs* o : {&model, &table1, &table2})
    for (std::size_t i = 0; i < o->batch.size(); ++i) CHECK(same(o->batch[i], o->scalar[i]));
  CHECK(std::isnan(table1.batch[5]));  // NaN SOC
  CHECK(model.batch[5] == 1e9);        // NaN SOC: disc is NaN, the select takes 1e9
  CHECK(std::isnan(table2.batch[9]));  // NaN power

  SECTION("4 and 8 lanes at the baseline") {
    Outputs m, a, b;
    evaluate_baseline_wide<4>(t, in, m, a, b);
    check_outputs(m, model);
    check_outputs(a, table1);
    check_outputs(b, table2);
    evaluate_baseline_wide<8>(t, in, m, a, b);
    check_outputs(m, model);
    check_outputs(a, table1);
    check_outputs(b, table2);
  }
#if defined(__x86_64__)
  SECTION("AVX2 (target attribute, chosen at run time)") {
    if (!(__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))) {
      WARN("the CPU has no AVX2 and FMA: not run");
      return;
    }
    Outputs m, a, b;
    evaluate_avx2(t, in, m, a, b);
    check_outputs(m, model);
    check_outputs(a, table1);
    check_outputs(b, table2);
    CHECK(call_out_of_line_avx2() == 2 * (1 + 4 + 12 + 32));
  }
  SECTION("AVX-512 (target attribute, chosen at run time)") {
    if (!(__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq"))) {
      WARN("the CPU has no AVX-512 F and DQ: not run");
      return;
    }
    Outputs m, a, b;
    evaluate_avx512(t, in, m, a, b);
    check_outputs(m, model);
    check_outputs(a, table1);
    check_outputs(b, table2);
  }
#endif
}
