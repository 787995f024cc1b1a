// The AVX-512 and AVX2 passes 2 against the portable pass 2 on the same inputs (consecutive,
// window and gather paths, masked points, non-finite model results, clamping, partial vectors,
// one to four states), and their use by the engine. The kernels are built on x86-64 and run
// where the CPU has AVX-512 F and DQ (AVX2 and FMA); CI sets DPEMS_EXPECT_AVX512=1 on such
// machines (they have both) so that a kernel that was not built or not used fails here instead
// of passing vacuously.

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <numbers>
#include <phev_study/studies.hpp>
#include <random>
#include <vector>

using dpems::Axis;

namespace {
/// An axis of n points over [lo, hi] whose spacing varies 4:1 (0.4 to 1.6 times the uniform
/// one, smoothly): a non-uniform grid axis.
Axis warped_axis(double lo, double hi, std::size_t n) {
  std::vector<double> p(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double u = static_cast<double>(i) / static_cast<double>(n - 1);
    p[i] = lo + (hi - lo) * (u + 0.6 * std::sin(2 * std::numbers::pi * u) / (2 * std::numbers::pi));
  }
  return Axis::breakpoints(p);
}

/// Grid g with every axis warped (same ranges and sizes).
template <std::size_t N>
dpems::Grid<N> warped(const dpems::Grid<N>& g) {
  std::array<Axis, N> a;
  for (std::size_t d = 0; d < N; ++d)
    a[d] = warped_axis(g.axis(d).lo(), g.axis(d).hi(), g.extent(d));
  return dpems::Grid<N>(a);
}

[[maybe_unused]] bool avx512_expected() {
  const char* e = std::getenv("DPEMS_EXPECT_AVX512");
  return e && std::string(e) == "1";
}

#if defined(DPEMS_HAVE_AVX512_PASS2) && defined(DPEMS_HAVE_AVX2_PASS2)
constexpr std::size_t L = dpems::detail::segment_length;

struct Minima {
  alignas(64) double bJ[L], bJt[L], bL[L], jL[L], bLt[L], aJ[L], aJt[L], aL[L], okv[L], nfv[L];
  Minima() {
    for (std::size_t t = 0; t < L; ++t) {
      bJ[t] = bJt[t] = bL[t] = bLt[t] = std::numeric_limits<double>::infinity();
      jL[t] = 1e10;
      aJ[t] = aJt[t] = aL[t] = -1;
      okv[t] = nfv[t] = -7;  // overwritten for every point of the segment
    }
  }
};

/// The running minima and argmins of two kernels agree.
template <bool Level>
void require_same(const Minima& a, const Minima& b, std::size_t len) {
  for (std::size_t t = 0; t < len; ++t) {
    INFO("point " << t << " of " << len);
    REQUIRE(a.aJ[t] == b.aJ[t]);
    REQUIRE(a.bJ[t] == Approx(b.bJ[t]).epsilon(1e-13));
    if (Level) {
      REQUIRE(a.aJt[t] == b.aJt[t]);
      REQUIRE(a.bJt[t] == Approx(b.bJt[t]).epsilon(1e-13));
      REQUIRE(a.aL[t] == b.aL[t]);
      REQUIRE(a.bL[t] == Approx(b.bL[t]).margin(1e-13));
      REQUIRE(a.jL[t] == Approx(b.jL[t]).epsilon(1e-13));
    }
  }
}

enum class Isa { avx512, avx2 };

/// The vector pass 2 of instruction set I over a batch (clamping as `clamp` says).
template <Isa I, std::size_t N, bool Level>
void vector_pass2(bool clamp, const dpems::detail::SimdAxes<N>& ax, const double* batch,
                  const double* controls, std::size_t nb, std::size_t len, const double* jn,
                  const double* ln, Minima& m, double* okv, double* nfv,
                  dpems::detail::SimdPathCounts& counts) {
  const dpems::detail::SimdMinima mins{m.bJ, m.aJ, m.bJt, m.aJt, m.bL, m.aL, m.jL, m.bLt};
  // the tables' differences along axis 0, as the engine makes them for the kernels
  const auto size = static_cast<std::size_t>(ax.table_size);
  const std::size_t n0 = N > 1 ? static_cast<std::size_t>(ax.stride[N > 1 ? 1 : 0]) : size;
  std::vector<double> dj(size), dl(size);
  dpems::detail::axis0_differences(jn, dj.data(), n0, size);
  if (ln) dpems::detail::axis0_differences(ln, dl.data(), n0, size);
  const auto run = [&]<bool Clamp>() {
    if constexpr (I == Isa::avx512) {
      dpems::detail::pass2_avx512<N, Level, Clamp, L>(
          ax, batch, controls, nb, len, jn, ln, dj.data(), dl.data(), 1e-3, mins, okv, nfv, counts);
    } else {
      dpems::detail::pass2_avx2<N, Level, Clamp, L>(ax, batch, controls, nb, len, jn, ln, dj.data(),
                                                    dl.data(), 1e-3, mins, okv, nfv, counts);
    }
  };
  clamp ? run.template operator()<true>() : run.template operator()<false>();
}

/// Runs the kernels over six random controls of one segment and compares every output.
template <Isa I, std::size_t N, bool Level>
dpems::detail::SimdPathCounts compare(const dpems::Grid<N>& g, bool clamp, std::size_t len,
                                      double spread, std::mt19937& rng) {
  const std::size_t P = g.size();
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::vector<double> jn(P), ln(P);
  // the level: about 40 % of the grid inside the level set; or in terraces, so that many
  // controls tie on it exactly, within level_tie (1e-12) and just beyond it (rule 3's ties)
  const bool terraces = U(rng) < 0.5;
  for (std::size_t q = 0; q < P; ++q) {
    jn[q] = 10 * U(rng);
    ln[q] = U(rng) - 0.4;
    if (terraces) {
      const double r = U(rng);
      ln[q] = std::floor(ln[q] * 4) / 4 + (r < 0.6 ? 0.0 : r < 0.8 ? 4e-13 : -3e-12);
    }
  }
  const dpems::detail::FastGrid<N> fg(g);
  dpems::State<N> nlo, nhi;
  const auto lookups = dpems::detail::axis_lookups(g);
  dpems::detail::SimdAxes<N> ax = dpems::detail::simd_axes_of(g, clamp, lookups);
  bool uniform = true;
  for (std::size_t d = 0; d < N; ++d) {
    const Axis& a = g.axis(d);
    // next-stage bounds cut off a little of each axis
    nlo[d] = a.lo() + 0.05 * (a.hi() - a.lo());
    nhi[d] = a.hi() - 0.05 * (a.hi() - a.lo());
    // an axis across zero: a bound of zero, of either sign (the vector kernels test the bounds
    // by the sign of v - lo and hi - v, where a next state of -0 or +0 on it must pass)
    if (a.lo() < 0 && a.hi() > 0) {
      const double z = U(rng) < 0.5 ? 0.0 : -0.0;
      (U(rng) < 0.5 ? nlo[d] : nhi[d]) = z;
    }
    ax.next_lo[d] = nlo[d];
    ax.next_hi[d] = nhi[d];
    // a non-uniform axis takes the kernels' look-up
    REQUIRE((ax.points[d] == nullptr) == a.is_uniform());
    uniform = uniform && a.is_uniform();
  }
  const auto portable =
      uniform ? dpems::detail::pass2<N, Level, true> : dpems::detail::pass2<N, Level, false>;

  // a: portable pass, one control at a time; b: AVX-512, one control per call; m: AVX-512,
  // all controls in one batch (minima in registers across controls)
  constexpr std::size_t nc = 6, slot_size = (N + 2) * L;
  Minima a, b, m;
  dpems::detail::SimdPathCounts paths, batch_counts;
  std::vector<double> batch(nc * slot_size);  // (the kernel needs no alignment of it)
  double* const batch0 = batch.data();
  double controls[nc];
  double reachable_all = 0, nonfinite_all = 0;
  const double row_start = U(rng);
  for (std::size_t c = 0; c < nc; ++c) {
    double* const nx = batch0 + c * slot_size;  // N rows of next states, L apart
    double* const cost = nx + N * L;
    double* const feas = nx + (N + 1) * L;
    for (std::size_t t = 0; t < len; ++t) {
      for (std::size_t d = 0; d < N; ++d) {
        const Axis& ad = g.axis(d);
        const double span = ad.hi() - ad.lo();
        // neighbouring points move to neighbouring places (the window path), plus noise of
        // `spread` cells (the gather path when large); a little outside the grid on both sides
        const double base = d == 0 ? static_cast<double>(t) / static_cast<double>(L) : row_start;
        const double noise = spread * (U(rng) - 0.5) * span / static_cast<double>(ad.size());
        nx[d * L + t] = ad.lo() - 0.1 * span + 1.2 * span * base + noise;
        // spread 0: point t moves to cell t + 3 exactly (the consecutive-cells path)
        if (spread == 0.0 && d == 0)
          nx[t] = ad.lo() + (static_cast<double>(t % (ad.size() - 4) + 3) + 0.2 + 0.6 * U(rng)) *
                                span / static_cast<double>(ad.size() - 1);
      }
      // some next states exactly on a breakpoint (the look-up's edge on non-uniform axes)
      if (U(rng) < 0.05)
        for (std::size_t d = 0; d < N; ++d) {
          const Axis& ad = g.axis(d);
          nx[d * L + t] = ad[std::min(
              ad.size() - 1, static_cast<std::size_t>(U(rng) * static_cast<double>(ad.size())))];
        }
      // some exactly on the next stage's bounds, or a zero of either sign (see nlo above)
      for (std::size_t d = 0; d < N; ++d) {
        const double r = U(rng);
        if (r < 0.03) nx[d * L + t] = r < 0.015 ? nlo[d] : nhi[d];
        if (r > 0.97) nx[d * L + t] = r < 0.985 ? 0.0 : -0.0;
      }
      cost[t] = U(rng);
      feas[t] = U(rng) < 0.85 ? 1.0 : 0.0;
      const double r = U(rng);
      if (r < 0.02) cost[t] = std::numeric_limits<double>::quiet_NaN();
      if (r > 0.98) nx[t] = std::numeric_limits<double>::infinity();
    }
    const double cd = static_cast<double>(c);
    controls[c] = cd;
    portable(fg, nlo, nhi, clamp, nx, cost, feas, len, jn.data(), ln.data(), 1e-3, cd, a.bJ, a.aJ,
             a.bJt, a.aJt, a.bL, a.aL, a.jL, a.bLt, a.okv, a.nfv);
    dpems::detail::SimdPathCounts counts;
    vector_pass2<I, N, Level>(clamp, ax, nx, &controls[c], 1, len, jn.data(), ln.data(), b, b.okv,
                              b.nfv, counts);
    paths.window += counts.window;
    paths.gather += counts.gather;
    paths.consecutive += counts.consecutive;
    double reachable = 0, nonfinite = 0;
    for (std::size_t t = 0; t < len; ++t) {
      reachable += a.okv[t];
      nonfinite += a.nfv[t];
    }
    reachable_all += reachable;
    nonfinite_all += nonfinite;
    REQUIRE(static_cast<double>(counts.reachable) == reachable);
    REQUIRE(static_cast<double>(counts.nonfinite) == nonfinite);
    for (std::size_t t = 0; t < len; ++t) {
      INFO("control " << c << ", point " << t << " of " << len);
      REQUIRE(a.okv[t] == b.okv[t]);
      REQUIRE(a.nfv[t] == b.nfv[t]);
    }
    require_same<Level>(a, b, len);
  }
  vector_pass2<I, N, Level>(clamp, ax, batch0, controls, nc, len, jn.data(), ln.data(), m, nullptr,
                            nullptr, batch_counts);
  REQUIRE(static_cast<double>(batch_counts.reachable) == reachable_all);
  REQUIRE(static_cast<double>(batch_counts.nonfinite) == nonfinite_all);
  require_same<Level>(a, m, len);
  return paths;
}
#endif
}  // namespace

#if defined(DPEMS_HAVE_AVX512_PASS2) && defined(DPEMS_HAVE_AVX2_PASS2)
namespace {
/// The vector pass 2 of instruction set I against the portable one on grids of one to four
/// states, uniform and not, every segment length, spread and clamp; checks that every corner
/// path ran.
template <Isa I>
void compare_on_all_grids(std::mt19937& rng) {
  dpems::detail::SimdPathCounts total;
  const auto add = [&](dpems::detail::SimdPathCounts p) {
    total.window += p.window;
    total.gather += p.gather;
    total.consecutive += p.consecutive;
  };
  // uniform axes (U) and non-uniform ones (W: spacing varying 4:1 along the axis; G:
  // geometric, 1.02 per step, a look-up table of about 4*10^4 bins)
  const auto U = [](double lo, double hi, std::size_t n) { return Axis::uniform(lo, hi, n); };
  const auto W = warped_axis;
  const auto G = [](double lo, double hi, std::size_t n) {
    std::vector<double> p(n);
    const double total = (std::pow(1.02, static_cast<double>(n - 1)) - 1) / 0.02;
    double step = (hi - lo) / total, at = lo;
    for (std::size_t i = 0; i < n; ++i, at += step, step *= 1.02) p[i] = at;
    p[n - 1] = hi;
    return Axis::breakpoints(p);
  };
  const dpems::Grid<1> g1(U(0.3, 0.8, 301)), n1(G(0.3, 0.8, 301));
  const dpems::Grid<2> g2(U(0.3, 0.8, 301), U(20, 60, 41)), n2(W(0.3, 0.8, 301), G(20, 60, 41));
  const dpems::Grid<3> g3(U(0.3, 0.8, 101), U(20, 60, 11), U(-1, 1, 5)),
      n3(U(0.3, 0.8, 101), W(20, 60, 11), W(-1, 1, 5));
  const dpems::Grid<4> g4(U(0.3, 0.8, 61), U(20, 60, 7), U(-1, 1, 5), U(0, 2, 4)),
      n4(W(0.3, 0.8, 61), W(20, 60, 7), U(-1, 1, 5), W(0, 2, 4));
  for (std::size_t len : {std::size_t{256}, std::size_t{61}, std::size_t{3}})
    for (double spread : {0.0, 0.5, 40.0})
      for (bool clamp : {false, true})
        for (bool uniform : {true, false}) {
          add(compare<I, 1, false>(uniform ? g1 : n1, clamp, len, spread, rng));
          add(compare<I, 1, true>(uniform ? g1 : n1, clamp, len, spread, rng));
          add(compare<I, 2, false>(uniform ? g2 : n2, clamp, len, spread, rng));
          add(compare<I, 2, true>(uniform ? g2 : n2, clamp, len, spread, rng));
          add(compare<I, 3, false>(uniform ? g3 : n3, clamp, len, spread, rng));
          add(compare<I, 3, true>(uniform ? g3 : n3, clamp, len, spread, rng));
          add(compare<I, 4, false>(uniform ? g4 : n4, clamp, len, spread, rng));
          add(compare<I, 4, true>(uniform ? g4 : n4, clamp, len, spread, rng));
        }
  // every path ran: consecutive cells (plain loads), other windows (permutes), gathers
  CHECK(total.consecutive > 100);
  CHECK(total.window - total.consecutive > 100);
  CHECK(total.gather > 100);
}
}  // namespace
#endif

TEST_CASE("AVX-512 pass 2 equals the portable pass 2, one to four states", "[kernel]") {
#if defined(DPEMS_HAVE_AVX512_PASS2) && defined(DPEMS_HAVE_AVX2_PASS2)
  if (!dpems::detail::avx512_available()) {
    REQUIRE_FALSE(avx512_expected());  // CI's AVX-512 machines: the kernel must run
    WARN("this CPU has no AVX-512 F/DQ: only the portable pass 2 runs here");
    return;
  }
  std::mt19937 rng(20261213);
  compare_on_all_grids<Isa::avx512>(rng);
#else
  REQUIRE_FALSE(avx512_expected());  // CI's native stage: the kernel must be built in
  WARN("not built for AVX-512: only the portable pass 2 exists in this build");
#endif
}

TEST_CASE("AVX2 pass 2 equals the portable pass 2, one to four states", "[kernel]") {
#if defined(DPEMS_HAVE_AVX512_PASS2) && defined(DPEMS_HAVE_AVX2_PASS2)
  if (!dpems::detail::avx2_available()) {
    REQUIRE_FALSE(avx512_expected());  // CI's AVX-512 machines have AVX2 too
    WARN("this CPU has no AVX2/FMA: only the portable pass 2 runs here");
    return;
  }
  std::mt19937 rng(20261215);
  compare_on_all_grids<Isa::avx2>(rng);
#else
  REQUIRE_FALSE(avx512_expected());
  WARN("not built with the AVX2 kernel: only the portable pass 2 exists in this build");
#endif
}

TEST_CASE("the engine reports its kernel and takes the window path on the HEV", "[kernel]") {
  dpems::hev::StudySettings s;
  s.soc_points = 61;
  s.temp_points = 21;
  s.control_points = 21;
  const auto hev = dpems::hev::ParallelHev::load(DPEMS_DATA_DIR);
  const auto cyc =
      dpems::hev::load_cycle(std::string(DPEMS_DATA_DIR) + "/cycles/jn1015_with_gears.csv");
  const auto r = dpems::hev::run_study_c(hev, cyc, s);
  REQUIRE(r.status == dpems::Status::optimal);
  const auto& d = r.diagnostics;
#if defined(DPEMS_HAVE_AVX512_PASS2)
  if (!dpems::detail::avx512_available()) {
    REQUIRE_FALSE(avx512_expected());
    REQUIRE(std::string(dpems::to_string(d.kernel)) == "portable");
    return;
  }
  REQUIRE(std::string(dpems::to_string(d.kernel)) == "avx512-fused");
  // the window path carries most blocks on physical dynamics
  CHECK(d.kernel_paths.window > 4 * d.kernel_paths.gather);
#else
  REQUIRE_FALSE(avx512_expected());
  REQUIRE(std::string(dpems::to_string(d.kernel)) == "portable");
  REQUIRE(d.kernel_paths.window + d.kernel_paths.gather == 0);
#endif
}

namespace {
/// Two backward passes of one problem agree to rounding (fused multiply-adds in the vector code):
/// costs (and levels) at stage 0 within 1e-9 relative, nearly all argmins equal (a different
/// argmin only where two controls tie to rounding).
template <class R>
void require_agree(const R& x, const R& c, bool level, std::size_t stages, const char* what) {
  const std::size_t P = c.cost0.size();
  double worst = 0;
  std::string where = "none";
  const auto track = [&](const char* table, std::size_t q, double a, double b) {
    const double d = std::abs(a - b) / std::max(1.0, std::abs(b));
    if (d <= worst) return;
    worst = d;
    where = std::string(table) + " at point " + std::to_string(q) + ": " + std::to_string(a) +
            " against " + std::to_string(b);
  };
  for (std::size_t q = 0; q < P; ++q) {
    track("cost", q, x.cost0[q], c.cost0[q]);
    if (level) track("level", q, x.level0[q], c.level0[q]);
  }
  std::size_t same = 0, n = 0;
  for (std::size_t k = 0; k < stages; ++k)
    for (std::size_t q = 0; q < P; ++q, ++n) same += x.control_index(k, q) == c.control_index(k, q);
  INFO(what << ": worst difference " << worst << " (" << where << "), equal argmins " << same
            << " of " << n);
  CHECK(worst <= 1e-9);
  CHECK(static_cast<double>(same) >= 0.999 * static_cast<double>(n));
}

/// The backward pass of a study problem with every kernel the CPU has: the default (the fused
/// AVX-512 kernel for these point-split models where the CPU has AVX-512) and the AVX2 kernel,
/// each with and without the split (the model pass, then the vector pass 2), against the
/// portable one: the same evaluations and feasible sets, costs and argmins as require_agree.
template <class Model>
void kernels_agree(const dpems::Problem<Model>& p, const char* fused_name, dpems::Options o = {}) {
  o.threads = 1;
  o.kernel = dpems::Kernel::portable;
  const auto c = dpems::backward(p, o);
  o.use_split = false;  // (every control evaluated: no veto by `prepare`)
  const auto d = dpems::backward(p, o);
  REQUIRE(std::string(dpems::to_string(c.diagnostics.kernel)) == "portable");
  struct Case {
    dpems::Kernel kernel;
    std::string fused, split_free;
  };
  std::vector<Case> cases;
#if defined(DPEMS_HAVE_AVX512_PASS2) && defined(DPEMS_HAVE_AVX2_PASS2)
  if (dpems::detail::avx512_available())
    cases.push_back({dpems::Kernel::automatic, fused_name, "avx512"});
  if (dpems::detail::avx2_available())
    cases.push_back({dpems::Kernel::avx2, std::string(fused_name).replace(0, 6, "avx2"), "avx2"});
#else
  (void)fused_name;
#endif
  if (cases.size() < 2) REQUIRE_FALSE(avx512_expected());
  const bool level = o.final_state == dpems::FinalStateMethod::level_set;
  for (const Case& k : cases) {
    o.kernel = k.kernel;
    o.use_split = true;
    const auto a = dpems::backward(p, o);
    o.use_split = false;
    const auto b = dpems::backward(p, o);
    REQUIRE(std::string(dpems::to_string(a.diagnostics.kernel)) == k.fused);
    REQUIRE(std::string(dpems::to_string(b.diagnostics.kernel)) == k.split_free);
    REQUIRE(a.diagnostics.evaluations == c.diagnostics.evaluations);
    REQUIRE(a.diagnostics.infeasible_arcs == c.diagnostics.infeasible_arcs);
    REQUIRE(b.diagnostics.evaluations == d.diagnostics.evaluations);
    REQUIRE(b.diagnostics.infeasible_arcs == d.diagnostics.infeasible_arcs);
    require_agree(a, c, level, p.stages(), k.fused.c_str());
    require_agree(b, c, level, p.stages(), k.split_free.c_str());
  }
}
}  // namespace

TEST_CASE("the fused, split-free and portable kernels agree on the HEV studies", "[kernel]") {
  const auto hev = dpems::hev::ParallelHev::load(DPEMS_DATA_DIR);
  const auto cyc =
      dpems::hev::load_cycle(std::string(DPEMS_DATA_DIR) + "/cycles/jn1015_with_gears.csv");
  dpems::hev::StudySettings s;
  s.soc_points = 101;
  s.temp_points = 21;
  s.control_points = 21;
  SECTION("study A (one state), level set") {
    kernels_agree(dpems::hev::detail::soc_problem(dpems::hev::SocModel<1>{hev}, cyc, s, hev),
                  "avx512-fused");
  }
  SECTION("study C (two states)") {
    kernels_agree(
        dpems::hev::detail::soc_temp_problem(dpems::hev::SocTempModel<1>{hev}, cyc, s, hev),
        "avx512-fused");
  }
  // the penalty method (no level set) and clamped next states, on the first 200 stages
  auto short_cycle = cyc;
  short_cycle.stages.resize(200);
  dpems::Options o;
  o.final_state = dpems::FinalStateMethod::penalty;
  o.out_of_grid = dpems::OutOfGrid::clamp;
  SECTION("study A, penalty, clamped") {
    kernels_agree(
        dpems::hev::detail::soc_problem(dpems::hev::SocModel<1>{hev}, short_cycle, s, hev),
        "avx512-fused", o);
  }
  SECTION("study A, boundary line") {
    dpems::Options b;
    b.final_state = dpems::FinalStateMethod::boundary_line;
    kernels_agree(dpems::hev::detail::soc_problem(dpems::hev::SocModel<1>{hev}, cyc, s, hev),
                  "avx512-fused", b);
  }
  SECTION("study A, boundary line, clamped") {
    dpems::Options b = o;
    b.final_state = dpems::FinalStateMethod::boundary_line;
    kernels_agree(
        dpems::hev::detail::soc_problem(dpems::hev::SocModel<1>{hev}, short_cycle, s, hev),
        "avx512-fused", b);
  }
  // non-uniform axes: the kernels look their cells up (AxisLookup)
  SECTION("study C on non-uniform axes") {
    auto p =
        dpems::hev::detail::soc_temp_problem(dpems::hev::SocTempModel<1>{hev}, short_cycle, s, hev);
    p.states = warped(p.states);
    REQUIRE_FALSE(p.states.axis(0).is_uniform());
    REQUIRE_FALSE(p.states.axis(1).is_uniform());
    kernels_agree(p, "avx512-fused");
  }
  SECTION("study A on a non-uniform axis, boundary line, clamped") {
    auto p = dpems::hev::detail::soc_problem(dpems::hev::SocModel<1>{hev}, short_cycle, s, hev);
    p.states = warped(p.states);
    dpems::Options b = o;
    b.final_state = dpems::FinalStateMethod::boundary_line;
    kernels_agree(p, "avx512-fused", b);
  }
  SECTION("study C, penalty, clamped") {
    kernels_agree(
        dpems::hev::detail::soc_temp_problem(dpems::hev::SocTempModel<1>{hev}, short_cycle, s, hev),
        "avx512-fused", o);
  }
}

namespace {
/// A two-state point-split model whose point data (three floats, 12 bytes) are not whole 8-byte
/// words, so the engine stores them as an array of structs, not as words.
struct FloatPoints {
  static constexpr std::size_t state_dim = 2;
  static constexpr std::size_t control_dim = 1;
  struct Exogenous {};
  struct Prepared {
    double u = 0;
  };
  struct PointData {
    float gain = 0, drift = 0, cost = 0;
  };
  static PointData data_at(const dpems::State<2>& x) {
    return {static_cast<float>(0.04 * (1 + x[0] * x[1])), static_cast<float>(0.01 * x[0]),
            static_cast<float>(0.1 * x[1] * x[1])};
  }
  Prepared prepare(const dpems::Control<1>& u, const Exogenous&, const dpems::Stage&) const {
    return {u[0] - 0.5};
  }
  PointData point_data(const dpems::State<2>& x) const { return data_at(x); }
  dpems::StepResult<2> step_point(const dpems::State<2>& x, const PointData& d, const Prepared& p,
                                  const dpems::Stage&) const {
    const double g = d.gain;
    return {{x[0] + g * p.u, x[1] - 0.5 * g * p.u + d.drift}, p.u * p.u + d.cost, true};
  }
  dpems::StepResult<2> step_prepared(const dpems::State<2>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    return step_point(x, data_at(x), p, s);
  }
  dpems::StepResult<2> step(const dpems::State<2>& x, const dpems::Control<1>& u,
                            const Exogenous& w, const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};
}  // namespace

TEST_CASE("point data stored as structs (not words) take the fused kernel and agree", "[kernel]") {
  static_assert(
      !dpems::detail::PointStore<FloatPoints::PointData, dpems::detail::segment_length>::soa);
  const dpems::Problem<FloatPoints> p{
      .states = dpems::Grid<2>(Axis::uniform(0, 1, 301), Axis::uniform(0, 1, 7)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 13)),
      .exogenous = std::vector<FloatPoints::Exogenous>(15),
      .target = {{0.4, 0.0}, {0.6, 1.0}}};
  kernels_agree(p, "avx512-fused");
}

namespace {
/// A split model without point data: `prepare` (a veto on the largest controls), then
/// `step_prepared` per arc with a part computed from the state alone (and `step`, both). The
/// unfused vector
/// kernels evaluate it for a full batch of 8 controls at once (pass1_batch, the state's part
/// shared by the batch) and the last, partial batch per control.
struct SplitStores {
  static constexpr std::size_t state_dim = 2;
  static constexpr std::size_t control_dim = 1;
  struct Exogenous {
    double load = 0;
  };
  struct Prepared {
    bool feasible = true;
    double u = 0;
  };
  Prepared prepare(const dpems::Control<1>& u, const Exogenous& w, const dpems::Stage&) const {
    return {u[0] < 0.93, u[0] - w.load};
  }
  dpems::StepResult<2> step_prepared(const dpems::State<2>& x, const Prepared& p,
                                     const dpems::Stage&) const {
    const double g = 0.04 * (1 + std::sqrt(x[0] + 0.1) * x[1]);  // the state's part
    const double n0 = x[0] + g * p.u;
    return {{n0, x[1] - 0.5 * g * p.u + 0.01 * x[0]}, p.u * p.u + 0.1 * x[1] * x[1], n0 > 0.02};
  }
  dpems::StepResult<2> step(const dpems::State<2>& x, const dpems::Control<1>& u,
                            const Exogenous& w, const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};
}  // namespace

TEST_CASE("split and plain steps run in batches on the vector kernels and agree", "[kernel]") {
  static_assert(dpems::form_of<SplitStores>() == dpems::ModelForm::split);
  std::vector<SplitStores::Exogenous> w(15);
  for (std::size_t k = 0; k < w.size(); ++k) w[k].load = 0.4 + 0.03 * static_cast<double>(k % 5);
  // 23 controls, 2 vetoed: two full batches and a partial one of 5 (split); 23 = 8 + 8 + 7
  // without the veto (plain)
  const dpems::Problem<SplitStores> p{
      .states = dpems::Grid<2>(Axis::uniform(0, 1, 301), Axis::uniform(0, 1, 7)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 23)),
      .exogenous = w,
      .target = {{0.4, 0.0}, {0.6, 1.0}}};
  kernels_agree(p, "avx512");
  dpems::Options o;
  o.final_state = dpems::FinalStateMethod::penalty;
  kernels_agree(p, "avx512", o);
}

TEST_CASE("the boundary lines folded into the table interpolate as boundary_interp", "[kernel]") {
  std::mt19937 rng(20261215);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const Axis ax = Axis::uniform(0.3, 0.8, 26);
  std::size_t folded = 0, refused = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<double> J(ax.size()), out;
    for (double& j : J) j = 5 + U(rng);
    dpems::BoundaryLine bl;
    bl.empty = false;
    // lines anywhere, often in one cell, sometimes exactly on grid points or at the axis ends
    bl.lo = 0.3 + 0.5 * U(rng);
    bl.hi = std::min(0.8, bl.lo + (trial % 3 == 0 ? 0.02 * U(rng) : 0.5 * U(rng)));
    if (trial % 7 == 0) bl.lo = ax[static_cast<std::size_t>(U(rng) * 20)];
    if (trial % 11 == 0) bl.hi = 0.8;
    if (bl.hi < bl.lo) std::swap(bl.lo, bl.hi);
    bl.cost_lo = 4 + U(rng);
    bl.cost_hi = 4 + U(rng);
    if (!dpems::detail::fold_lines(ax, bl, J, out)) {
      ++refused;
      continue;
    }
    ++folded;
    for (int i = 0; i <= 50; ++i) {
      const double x = bl.lo + (bl.hi - bl.lo) * i / 50.0;
      const auto c = ax.locate(x);
      const double plain = out[c.index] + c.weight * (out[c.index + 1] - out[c.index]);
      INFO("trial " << trial << ", lines " << bl.lo << " " << bl.hi << ", x " << x);
      REQUIRE(plain == Approx(dpems::detail::boundary_interp(ax, J.data(), bl, x)).epsilon(1e-12));
    }
  }
  // refused only where a line is within 1/1000 of a cell of a grid point or of the other line:
  // here about 5 % (98 and 102 of 2000 with two builds' rounding), as the trials put line ends
  // on grid points on purpose
  CHECK(folded >= 1800);
  CHECK(refused + folded == 2000);
}

namespace {
/// Three coupled stores, point-split (the per-point gain and leak from the state): the vector
/// kernels read 4 corner rows per point.
struct ThreeStores {
  static constexpr std::size_t state_dim = 3;
  static constexpr std::size_t control_dim = 1;
  struct Exogenous {};
  struct Prepared {
    double u = 0;
  };
  struct PointData {
    double gain = 0, leak = 0;
  };
  static PointData data_at(const dpems::State<3>& x) {
    return {0.04 * (1 + x[1] * x[2]), 0.01 * x[2]};
  }
  Prepared prepare(const dpems::Control<1>& u, const Exogenous&, const dpems::Stage&) const {
    return {u[0] - 0.5};
  }
  PointData point_data(const dpems::State<3>& x) const { return data_at(x); }
  dpems::StepResult<3> step_point(const dpems::State<3>& x, const PointData& d, const Prepared& p,
                                  const dpems::Stage&) const {
    return {{x[0] + d.gain * p.u, x[1] + 0.02 * (x[0] - x[1]) - d.leak, x[2] + 0.1 * p.u * p.u},
            p.u * p.u + d.leak + 0.01 * x[1],
            true};
  }
  dpems::StepResult<3> step_prepared(const dpems::State<3>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    return step_point(x, data_at(x), p, s);
  }
  dpems::StepResult<3> step(const dpems::State<3>& x, const dpems::Control<1>& u,
                            const Exogenous& w, const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};
}  // namespace

TEST_CASE("three states run on the vector kernels and agree with the portable one", "[kernel]") {
  const dpems::Problem<ThreeStores> p{
      .states =
          dpems::Grid<3>(Axis::uniform(0, 1, 61), Axis::uniform(0, 1, 9), Axis::uniform(0, 1, 7)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 13)),
      .exogenous = std::vector<ThreeStores::Exogenous>(12),
      .target = {{0.4, 0.0, 0.0}, {0.6, 1.0, 1.0}}};
  kernels_agree(p, "avx512-fused");
  dpems::Options o;
  o.final_state = dpems::FinalStateMethod::penalty;
  o.out_of_grid = dpems::OutOfGrid::clamp;
  kernels_agree(p, "avx512-fused", o);
}

namespace {
namespace ds = dpems::simd;

/// A storage model with a vector step (docs/concepts.md, "The vector step"): `step_prepared`
/// and `step` are templates over the number type, with a table look-up, an exponential, a
/// square root, selects and a feasibility of three comparisons; controls u >= 0.9 are vetoed by
/// the prepared part. N states: the first is the charge, the others relax towards 0.3 d.
template <std::size_t N>
struct VectorStores {
  static constexpr std::size_t state_dim = N, control_dim = 1;
  using Exogenous = double;  // the demand
  struct Prepared {
    bool feasible;
    double p, cost;
  };
  ds::UniformTable1D ocv{
      Axis::uniform(0, 1, 11), {3.0, 3.3, 3.4, 3.5, 3.55, 3.6, 3.7, 3.8, 3.9, 4.0, 4.2}, "ocv"};
  Prepared prepare(const dpems::Control<1>& u, const double& w, const dpems::Stage&) const {
    return {u[0] < 0.9, w - u[0], 0.1 * u[0] * u[0]};
  }
  template <class T>
  DPEMS_SIMD_INLINE ds::Result<N, T> step_prepared(const ds::State<N, T>& x, const Prepared& p,
                                                   const dpems::Stage&) const {
    if (!p.feasible) return {.feasible = false};
    const T V = ocv.clamped(x[0]);
    const T R = 0.05 + 0.05 * ds::exp(-x[N - 1]);
    const T disc = V * V - 4.0 * R * p.p;
    const T I = (V - ds::sqrt(ds::max(disc, 0.0))) / (2.0 * R);
    ds::Result<N, T> r;
    r.next[0] = x[0] - 0.03 * I;
    for (std::size_t d = 1; d < N; ++d)
      r.next[d] = x[d] + 0.2 * R * I * I - 0.1 * (x[d] - 0.3 * static_cast<double>(d));
    r.cost = p.cost + ds::select(I > 0.0, 0.01 * R * I * I, T(0.0));
    r.feasible = (disc >= 0.0) && (I < 1.5) && (I > -1.5);
    return r;
  }
  template <class T>
  DPEMS_SIMD_INLINE ds::Result<N, T> step(const ds::State<N, T>& x, const dpems::Control<1>& u,
                                          const double& w, const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};
static_assert(dpems::form_of<VectorStores<2>>() == dpems::ModelForm::split);
static_assert(dpems::detail::vector_step<VectorStores<2>, dpems::ModelForm::split>());
static_assert(dpems::detail::vector_step<VectorStores<2>, dpems::ModelForm::plain>());
static_assert(dpems::simd::vector_step<VectorStores<3>>());  // the public check, as the docs say
static_assert(!dpems::simd::vector_step<ThreeStores>());     // point split: its own loop

template <std::size_t N>
dpems::Problem<VectorStores<N>> vector_stores_problem() {
  const std::size_t n[4][4] = {{301}, {61, 9}, {41, 7, 5}, {21, 5, 5, 3}};
  dpems::State<N> lo, hi;
  std::array<Axis, N> axes;
  for (std::size_t d = 0; d < N; ++d) {
    axes[d] = Axis::uniform(0, 1, n[N - 1][d]);
    lo[d] = d == 0 ? 0.4 : 0.0;
    hi[d] = d == 0 ? 0.6 : 1.0;
  }
  std::vector<double> demand(10);
  for (std::size_t k = 0; k < demand.size(); ++k) demand[k] = 0.4 * std::sin(0.9 * k);
  return {.states = std::apply([](const auto&... a) { return dpems::Grid<N>(a...); }, axes),
          .controls = dpems::ControlGrid<1>(Axis::uniform(-1, 1, 17)),
          .exogenous = demand,
          .target = {lo, hi}};
}

/// Every vector kernel the CPU has, with the split form and the plain one (both vector steps),
/// against the portable kernel (the double instantiation of the same templates).
template <std::size_t N>
void vector_steps_agree(dpems::FinalStateMethod method) {
  const auto p = vector_stores_problem<N>();
  dpems::Options o;
  o.threads = 1;
  o.final_state = method;
  o.kernel = dpems::Kernel::portable;
  const auto c = dpems::backward(p, o);
  REQUIRE(c.diagnostics.model_lanes == 1);
  [[maybe_unused]] const bool level = method == dpems::FinalStateMethod::level_set;
  int ran = 0;
#if defined(DPEMS_HAVE_AVX512_PASS2) && defined(DPEMS_HAVE_AVX2_PASS2)
  for (const auto kernel : {dpems::Kernel::avx512, dpems::Kernel::avx2}) {
    const bool wide = kernel == dpems::Kernel::avx512;
    if (!(wide ? dpems::detail::avx512_available() : dpems::detail::avx2_available())) continue;
    ++ran;
    for (const bool split : {true, false}) {
      o.kernel = kernel;
      o.use_split = split;
      const auto a = dpems::backward(p, o);
      INFO(N << " states, " << (wide ? "AVX-512" : "AVX2") << (split ? ", split" : ", plain"));
      CHECK(std::string(dpems::to_string(a.diagnostics.kernel)) ==
            (wide ? "avx512-fused" : "avx2-fused"));
      CHECK(a.diagnostics.model_lanes == (wide ? 8U : 4U));
      CHECK(a.diagnostics.model_form ==
            (split ? dpems::ModelForm::split : dpems::ModelForm::plain));
      CHECK(a.diagnostics.evaluations == c.diagnostics.evaluations);
      CHECK(a.diagnostics.infeasible_arcs == c.diagnostics.infeasible_arcs);
      CHECK(c.diagnostics.infeasible_arcs > 0);  // the feasibility test decides somewhere
      require_agree(a, c, level, p.stages(), split ? "split" : "plain");
    }
  }
#endif
  if (ran < 2) REQUIRE_FALSE(avx512_expected());
}
}  // namespace

TEST_CASE("vector steps run fused on AVX-512 and AVX2 and agree with the portable pass",
          "[kernel][vector-step]") {
  using M = dpems::FinalStateMethod;
  vector_steps_agree<1>(M::level_set);
  vector_steps_agree<1>(M::penalty);
  vector_steps_agree<1>(M::boundary_line);
  vector_steps_agree<2>(M::level_set);
  vector_steps_agree<2>(M::penalty);
  vector_steps_agree<3>(M::level_set);
  vector_steps_agree<4>(M::penalty);
}
