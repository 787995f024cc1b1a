// Final-state constraints: boundary line (one state) and level set against known answers, and
// the penalty method's bias on the reference HEV.

#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <utility>

#include <phev_study/studies.hpp>

#include "models.hpp"

using namespace testmodels;
using dpems::Axis;
using dpems::FinalStateMethod;

namespace {
struct Fishery {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const Exogenous&,
                            const dpems::Stage& s) const {
    const double growth = 0.02 * (x[0] - x[0] * x[0] / 1000.0);
    return {{x[0] + s.dt_s * (growth - u[0])}, -u[0] * s.dt_s, true};
  }
};
dpems::Problem<Fishery> fishery() {
  return {.states = dpems::Grid<1>(Axis::uniform(0, 1000, 201)),
          .controls = dpems::ControlGrid<1>(Axis::uniform(0, 10, 21)),
          .exogenous = std::vector<Fishery::Exogenous>(1000),
          .dt_s = {0.2},
          .target = {{750.0}, {1000.0}}};
}
}  // namespace

namespace {
/// Two stages: x + u with u in [0, 0.08] and cost u^2, then a forced step of -0.03; target
/// [0.5, 0.6], x0 = 0.5. The optimum is u = 0.03 (cost 9e-4). On 11 points the target is one cell
/// and the interpolated level at x0 is positive (0.03 at 0.5 and 0 at 0.6 after stage 0, and
/// u reaches 0.58 at most), so the grid sees no path, though one exists.
struct PushThenDrop {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const Exogenous&,
                            const dpems::Stage& s) const {
    if (s.index == 0) return {{x[0] + u[0]}, u[0] * u[0], true};
    return {{x[0] - 0.03}, 0.0, true};
  }
};
dpems::Problem<PushThenDrop> push_then_drop(std::size_t points) {
  return {.states = dpems::Grid<1>(Axis::uniform(0, 1, points)),
          .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.08, 9)),
          .exogenous = std::vector<PushThenDrop::Exogenous>(2),
          .target = {{0.5}, {0.6}}};
}
}  // namespace

TEST_CASE("a target the grid does not see from x0 but the trajectory reaches is suboptimal",
          "[final_state]") {
  const auto coarse = dpems::solve(push_then_drop(11), {0.5});
  INFO(coarse.message);
  CHECK(coarse.status == dpems::Status::suboptimal);
  CHECK_FALSE(coarse.ok());
  CHECK(std::string(dpems::to_string(coarse.status)) == "suboptimal");
  REQUIRE(coarse.states.size() == 3);  // the trajectory is kept: it meets every constraint
  CHECK(coarse.states.back()[0] >= 0.5);
  CHECK(coarse.states.back()[0] <= 0.6);
  CHECK(coarse.message.find("upper bound") != std::string::npos);
  CHECK(coarse.message.find("the target is 1 grid cell wide in state 0") != std::string::npos);
  // a finer grid sees the target: optimal, at the least cost, below the coarse grid's
  const auto fine = dpems::solve(push_then_drop(101), {0.5});
  REQUIRE(fine.status == dpems::Status::optimal);
  CHECK(fine.total_cost == Approx(9e-4).margin(1e-12));
  CHECK(coarse.total_cost > 2 * fine.total_cost);
}

TEST_CASE("a point target the grid does not see from x0: the hint asks for a band",
          "[final_state]") {
  // the engine widens the point 0.55 to the cell around it, [0.5, 0.6]: more points would not
  // make it wider in cells (the hint said so: "0 grid cells wide ... more grid points there
  // make it wider in cells")
  auto p = push_then_drop(11);
  p.target = {{0.55}, {0.55}};
  const auto s = dpems::solve(p, {0.5});
  INFO(s.message);
  CHECK(s.status == dpems::Status::suboptimal);
  CHECK_THAT(s.message,
             Catch::Matchers::Contains("narrower than one grid cell in state 0 (0 cells)"));
  CHECK_THAT(s.message, Catch::Matchers::Contains("[0.5, 0.6]"));
  CHECK_THAT(s.message, Catch::Matchers::Contains("a band several cells wide"));
  CHECK_THAT(s.message, !Catch::Matchers::Contains("make it wider"));
}

namespace {
/// One stage: x + u at cost u^2, u in [-0.1, 0.1]; from x0 = 0.5 the least cost into [lo, hi] >
/// 0.5 is (lo - 0.5)^2.
struct Nudge {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const Exogenous&,
                            const dpems::Stage&) const {
    return {{x[0] + u[0]}, u[0] * u[0], true};
  }
};
dpems::Problem<Nudge> nudge(std::size_t points) {
  return {.states = dpems::Grid<1>(Axis::uniform(0, 1, points)),
          .controls = dpems::ControlGrid<1>(Axis::uniform(-0.1, 0.1, 21)),
          .exogenous = std::vector<Nudge::Exogenous>(1),
          .target = {{0.53}, {0.57}}};
}
}  // namespace

TEST_CASE("an optimum outside a target the grid widened says so", "[final_state]") {
  // 11 points: cells of 0.1, so [0.53, 0.57] becomes [0.5, 0.6], which x0 = 0.5 is in already:
  // the optimum stays put at cost 0, outside the target as given (a trial's path ended 6.4 %
  // below the true optimum under the bare message "optimal")
  for (const FinalStateMethod m :
       {FinalStateMethod::level_set, FinalStateMethod::penalty, FinalStateMethod::boundary_line}) {
    const auto s = dpems::solve(nudge(11), {0.5}, {.final_state = m});
    INFO(dpems::to_string(m) << ": " << s.message);
    REQUIRE(s.status == dpems::Status::optimal);
    CHECK(s.states.back()[0] < 0.53);
    CHECK(s.total_cost < 1e-12);
    CHECK_THAT(s.message, Catch::Matchers::StartsWith("optimal on this grid, but the trajectory"));
    CHECK_THAT(s.message, Catch::Matchers::Contains("outside the target as given"));
    CHECK_THAT(s.message, Catch::Matchers::Contains("[0.53, 0.57]"));
    CHECK_THAT(s.message, Catch::Matchers::Contains("[0.5, 0.6]"));
    CHECK_THAT(s.message, Catch::Matchers::Contains("26 points"));
  }
  // 26 points, as the message says: cells of 0.04, the target is not widened (up to rounding)
  // and the path ends inside it (where the interpolated level lets it: the grid-gap note may
  // say the grid is coarse); and on 101 points
  const auto just = dpems::solve(nudge(26), {0.5});
  INFO(just.message);
  REQUIRE(just.status == dpems::Status::optimal);
  CHECK_THAT(just.message, !Catch::Matchers::Contains("outside the target as given"));
  CHECK(just.states.back()[0] >= 0.53 - 1e-9);
  CHECK(just.states.back()[0] <= 0.57 + 1e-9);
  const auto fine = dpems::solve(nudge(101), {0.5});
  INFO(fine.message);
  REQUIRE(fine.status == dpems::Status::optimal);
  CHECK(fine.message == "optimal");
  CHECK(fine.states.back()[0] >= 0.53 - 1e-9);
  CHECK(fine.total_cost == Approx(9e-4).margin(1e-9));
  // widened, but the path ends inside the target as given: the bare message
  auto inside = nudge(11);
  inside.target = {{0.46}, {0.54}};  // [0.45, 0.55] on this grid; x0 = 0.5 is inside both
  const auto in = dpems::solve(inside, {0.5});
  REQUIRE(in.status == dpems::Status::optimal);
  CHECK(in.message == "optimal");
}

TEST_CASE("boundary line on the toy problems", "[final_state]") {
  dpems::Problem<OneStage> one{.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                               .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
                               .exogenous = std::vector<None>(1),
                               .target = {{0.9}, {1.0}}};
  const auto a = dpems::solve(one, {0.0}, {.final_state = FinalStateMethod::boundary_line});
  REQUIRE(a.ok());
  CHECK(a.total_cost == Approx(0.81).margin(1e-9));
  dpems::Problem<Integrator> two{.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                                 .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
                                 .exogenous = std::vector<None>(2),
                                 .target = {{1.0}, {1.0}}};
  const auto b = dpems::solve(two, {0.0}, {.final_state = FinalStateMethod::boundary_line});
  REQUIRE(b.ok());
  CHECK(b.total_cost == Approx(0.5).margin(1e-9));
  // the lines: at stage 1 only x = 0..1 with a reachable step, at stage 2 the target band (the
  // point target widened to the grid cell at it, within the grid: [0.95, 1])
  REQUIRE(b.diagnostics.boundary_lo.size() == 3);
  CHECK(b.diagnostics.boundary_lo[2] == Approx(0.95));
  CHECK(b.diagnostics.boundary_hi[2] == Approx(1.0));
  CHECK(b.diagnostics.boundary_lo[1] == Approx(0.0).margin(1e-9));
  // an unreachable target: a status and no trajectory
  dpems::Problem<OneStage> far = one;
  far.states = dpems::Grid<1>(Axis::uniform(0, 5, 11));
  far.target = {{3.0}, {5.0}};
  const auto c = dpems::solve(far, {0.0}, {.final_state = FinalStateMethod::boundary_line});
  CHECK(c.status == dpems::Status::target_unreachable);
  CHECK(c.states.empty());
}

TEST_CASE("a target one grid cell wide up to rounding is not widened", "[final_state]") {
  // 51 points over [0.3, 0.8]: cells of 0.01, whose computed widths differ from 0.57 - 0.56 in
  // the last bits; a widening by rounding moved the band and set off phev_study's "narrower
  // than one grid cell" warning for a target exactly one cell wide
  const dpems::Grid<1> g(Axis::uniform(0.3, 0.8, 51));
  for (const auto& [lo, hi] : {std::pair{0.56, 0.57}, std::pair{0.555, 0.565}, std::pair{0.3, 0.31},
                               std::pair{0.79, 0.8}}) {
    const auto band = dpems::detail::target_band(dpems::Box<1>{{lo}, {hi}}, g);
    INFO("target [" << lo << ", " << hi << "]");
    CHECK(band.lo[0] == lo);
    CHECK(band.hi[0] == hi);
  }
  // half a cell is widened to the cell around its centre
  const auto half = dpems::detail::target_band(dpems::Box<1>{{0.56}, {0.565}}, g);
  CHECK(half.lo[0] == Approx(0.5575));
  CHECK(half.hi[0] == Approx(0.5675));
  CHECK(dpems::detail::target_cells(g.axis(0), 0.56, 0.57) == Approx(1.0));
  CHECK(dpems::detail::target_cells(g.axis(0), 0.75, 0.9) == Approx(5.0));
  CHECK(dpems::detail::target_cells(g.axis(0), 0.9, 1.0) == 0.0);
}

TEST_CASE("fishery: the boundary line hits the target and catches more than the level set",
          "[final_state]") {
  const auto p = fishery();
  const auto bl = dpems::solve(p, {250.0}, {.final_state = FinalStateMethod::boundary_line});
  const auto ls = dpems::solve(p, {250.0}, {.final_state = FinalStateMethod::level_set});
  INFO("boundary line " << bl.total_cost << " ends at " << bl.states.back()[0] << "; level set "
                        << ls.total_cost);
  REQUIRE(bl.ok());
  REQUIRE(ls.ok());
  // published with the ETH DPM tool at this grid: x_N = 750.000, cost -451.69
  CHECK(bl.states.back()[0] >= 750.0 - 1e-6);
  CHECK(bl.states.back()[0] <= 750.5);
  CHECK(bl.total_cost == Approx(-451.69).epsilon(0.005));
  CHECK(bl.total_cost < ls.total_cost);
  // the lines are reported for every stage; the lower one rises towards the target
  REQUIRE(bl.diagnostics.boundary_lo.size() == 1001);
  CHECK(bl.diagnostics.boundary_lo.back() == Approx(750.0));
  CHECK(bl.diagnostics.boundary_lo[990] < 750.0);
  CHECK(bl.diagnostics.boundary_lo[0] < 250.0);
  // the lower line against its closed form: with no catch (u = 0) the step from x reaches
  // x + 0.004 (x - x^2 / 1000), which is increasing on the grid, so the line of stage k is the
  // root of that quadratic at the next line (less the bounds' rounding slack, 1e-12 of the span)
  const auto line_before = [](double next) {
    const double a = 0.004 / 1000.0, b = 1.004, c = next - 1e-9;
    return (b - std::sqrt(b * b - 4.0 * a * c)) / (2.0 * a);
  };
  for (const std::size_t k : {0U, 1U, 100U, 500U, 900U, 990U, 999U}) {
    INFO("stage " << k);
    CHECK(bl.diagnostics.boundary_lo[k] ==
          Approx(line_before(bl.diagnostics.boundary_lo[k + 1])).margin(1e-8));
  }
}

namespace {
// line_edge on a predicate "x < r" with the gap g(x) (NaN where the step would be infeasible):
// the bracket it returns and the probes it took
struct EdgeRun {
  dpems::detail::LineBracket k;
  int probes;
};
EdgeRun edge(double r, const std::function<double(double)>& g, double tol) {
  int probes = 0;
  const auto probe = [&](double x) {
    ++probes;
    return dpems::detail::LineProbe{x < r, false, g(x)};
  };
  const dpems::detail::LineBracket k0{0.0, 1.0, probe(0.0), probe(1.0)};
  probes = 0;
  return {dpems::detail::line_edge(probe, k0, tol), probes};
}
}  // namespace

TEST_CASE("the line search brackets the line to the tolerance, in few probes when smooth",
          "[final_state]") {
  const double tol = 1e-12, nan = std::numeric_limits<double>::quiet_NaN();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(0.01, 0.99);
  int worst_smooth = 0, worst_any = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const double r = U(rng), s = 0.2 + 5 * U(rng);
    // gaps whose sign is the predicate's: linear, curved (as a battery's next SOC), steep on
    // one side only, infeasible (NaN) below a feasibility edge at r, and flat then jumping
    const std::vector<std::pair<bool, std::function<double(double)>>> gaps = {
        {true, [&](double x) { return s * (x - r); }},
        {true, [&](double x) { return std::exp(s * x) - std::exp(s * r); }},
        {false, [&](double x) { return x < r ? 1e-9 * (x - r) : 1e6 * (x - r); }},
        {false, [&](double x) { return x < r ? nan : x - r + 0.1; }},
        {false, [&](double x) { return x < r ? -1.0 : 1e-300; }},
    };
    for (const auto& [smooth, g] : gaps) {
      const EdgeRun e = edge(r, g, tol);
      INFO("r = " << r << ", s = " << s << ", bracket [" << e.k.a << ", " << e.k.b << "], "
                  << e.probes << " probes");
      REQUIRE(e.k.a < r);  // the ends keep their sides: a on the near side, b beyond
      REQUIRE(e.k.b >= r);
      REQUIRE(e.k.pa.left);
      REQUIRE_FALSE(e.k.pb.left);
      REQUIRE(e.k.b - e.k.a <= tol);
      if (smooth) worst_smooth = std::max(worst_smooth, e.probes);
      worst_any = std::max(worst_any, e.probes);
    }
  }
  // bisection alone takes 40 probes from [0, 1] to 1e-12; on smooth gaps the secant needs a
  // handful (measured: 2 on the lines, at most 13 on the exponentials), and whatever the gaps
  // the ITP bound allows at most 7 more than bisection
  CHECK(worst_smooth <= 16);
  CHECK(worst_any <= 47);
}

TEST_CASE("boundary line needs exactly one state", "[final_state]") {
  const dpems::Problem<TwoTanks> p{
      .states = dpems::Grid<2>(Axis::uniform(0, 1, 5), Axis::uniform(0, 1, 5)),
      .controls = dpems::ControlGrid<2>(Axis::uniform(0, 1, 2), Axis::uniform(0, 1, 2)),
      .exogenous = std::vector<None>(2)};
  CHECK_THROWS_WITH(
      dpems::solve(p, {0.0, 0.0}, {.final_state = FinalStateMethod::boundary_line}),
      Catch::Contains("boundary_line only for one-state problems") && Catch::Contains("level_set"));
}

TEST_CASE("two tanks: the level-set gap to 2 ln 2 shrinks as the grid is refined",
          "[final_state]") {
  auto cost = [](std::size_t n, std::size_t nu) {
    const dpems::Problem<TwoTanksSplit> p{
        .states = dpems::Grid<2>(Axis::uniform(0, 1, n), Axis::uniform(0, 1, n)),
        .controls = dpems::ControlGrid<2>(Axis::uniform(0, 1, nu), Axis::uniform(0, 1, nu)),
        .exogenous = std::vector<None>(200),
        .dt_s = {0.01},
        .target = {{0.5, 0.5}, {1.0, 1.0}}};
    const auto s = dpems::solve(p, {0.0, 0.0});
    REQUIRE(s.ok());
    return s.total_cost;
  };
  const double exact = 2 * std::log(2.0);
  const double coarse = cost(26, 11), fine = cost(51, 21);
  INFO("26 x 26 / 11 x 11: " << coarse << ", 51 x 51 / 21 x 21: " << fine);
  CHECK(std::abs(fine - exact) < std::abs(coarse - exact));
}

TEST_CASE("reference HEV study A: boundary line within 1 % of the converged optimum at 61 x 21",
          "[final_state]") {
  using namespace dpems::hev;
  const std::string data = DPEMS_DATA_DIR;
  const auto hev = ParallelHev::load(data);
  const auto cyc = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  auto fuel = [&](std::size_t n, std::size_t nu, FinalStateMethod m, double inf_cost = 0.0) {
    StudySettings st;
    st.soc_points = n;
    st.control_points = nu;
    st.options.final_state = m;
    st.options.infeasible_cost = inf_cost;
    st.accurate_final_state = false;
    const auto r = run_study_a(hev, cyc, st);
    REQUIRE(r.status == dpems::Status::optimal);
    return r.fuel_kg;
  };
  // converged reference: the level set on a 10x finer SOC grid (its change from 601 to 2001
  // points is below 0.01 %, docs/final-state.md)
  const double ref = fuel(601, 41, FinalStateMethod::level_set);
  const double bl = fuel(61, 21, FinalStateMethod::boundary_line);
  const double ls = fuel(61, 21, FinalStateMethod::level_set);
  const double pen = fuel(61, 21, FinalStateMethod::penalty);
  const double pen_1e10 = fuel(61, 21, FinalStateMethod::penalty, 1e10);
  INFO("reference " << ref << " kg; at 61 x 21: boundary line " << bl << ", level set " << ls
                    << ", penalty " << pen << " (automatic infeasible cost), " << pen_1e10
                    << " (1e10)");
  CHECK(std::abs(bl - ref) / ref < 0.01);
  CHECK(std::abs(ls - ref) / ref < 0.03);
  // the penalty's interpolation bias: more than 10 % with DPM's huge MyInf, less with the
  // automatic infeasible cost scaled to the problem, and still more than the other methods
  CHECK((pen_1e10 - ref) / ref > 0.10);
  CHECK(pen < pen_1e10);
  CHECK((pen - ref) / ref > 0.03);
}

namespace {
// x+ = min(x + u, 1), cost (v - 0.3)^2 + u: the control v moves nothing, so every v ties
// exactly in level; from x < 0.5 the target x_K = 1 is out of reach in one stage
struct TieModel {
  static constexpr std::size_t state_dim = 1, control_dim = 2;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<2>& u, const Exogenous&,
                            const dpems::Stage&) const {
    const double d = u[1] - 0.3;
    return {.next = {std::min(x[0] + u[0], 1.0)}, .cost = d * d + u[0], .feasible = true};
  }
};
}  // namespace

TEST_CASE("level set: controls that tie in level are broken by cost, alike on every kernel",
          "[final_state][session14]") {
  const dpems::Problem<TieModel> p{
      .states = dpems::Grid<1>(Axis::uniform(0, 1, 21)),
      .controls = dpems::ControlGrid<2>(Axis::uniform(0, 0.5, 6), Axis::uniform(0, 1, 11)),
      .exogenous = std::vector<TieModel::Exogenous>(1),
      .target = {.lo = {1.0}, .hi = {1.0}}};
  // every kernel this CPU and build run (the others refuse with InvalidInput: skipped)
  for (const auto kernel : {dpems::Kernel::portable, dpems::Kernel::avx2, dpems::Kernel::avx512}) {
    INFO("kernel " << static_cast<int>(kernel));
    dpems::Options o;
    o.kernel = kernel;
    dpems::BackwardOf<TieModel> b;
    try {
      b = dpems::backward(p, o);
    } catch (const dpems::InvalidInput&) {
      REQUIRE(kernel != dpems::Kernel::portable);
      continue;
    }
    for (std::size_t q = 0; q < 21; ++q) {
      const double x = 0.05 * static_cast<double>(q);
      INFO("x " << x);
      // unreachable below 0.5: the largest u (level 0.5 - x) at the cheapest v, 0.3 (cost 0.5);
      // from 0.5 on the cheapest u reaching 1 (1 - x, rounded up to the 0.1 grid), v 0.3 too
      const double u = x < 0.5 - 1e-9 ? 0.5 : std::ceil((1 - x) * 10 - 1e-9) / 10;
      CHECK(b.cost0[q] == Approx(u).margin(1e-12));
      CHECK(b.controls.control(b.control_map.get(0, q))[1] == Approx(0.3).margin(1e-12));
    }
  }
}

TEST_CASE(
    "penalty: a target out of reach is unreachable, also where negative stage costs take "
    "the start's cost below the infeasible cost",
    "[final_state][session18]") {
  // no fishing at all ends at 948 from 250: a population of at least 995 is out of reach. The
  // catch is a negative cost: the penalised start cost 4000 - 1100 of catch was below the
  // infeasible cost, and a trial got target_missed at a cost of -1098.9
  auto p = fishery();
  p.target = {.lo = {995.0}, .hi = {1000.0}};
  const auto none = dpems::simulate(p, {250.0}, std::vector<dpems::Control<1>>(1000, {0.0}));
  REQUIRE(none.states.back()[0] < 995.0);
  for (const auto fs : {dpems::FinalStateMethod::penalty, dpems::FinalStateMethod::level_set,
                        dpems::FinalStateMethod::boundary_line}) {
    INFO(dpems::to_string(fs));
    const auto s = dpems::solve(p, {250.0}, {.final_state = fs, .threads = 1});
    CHECK(s.status == dpems::Status::target_unreachable);
    if (fs == dpems::FinalStateMethod::penalty) {
      CHECK(s.diagnostics.start_cost < s.diagnostics.infeasible_cost);
      CHECK(s.diagnostics.start_cost > 0.5 * s.diagnostics.infeasible_cost);
    }
  }
  // and with an explicit infeasible cost (a re-trial's 1e5: target_missed at -1098.9). (A huge
  // one, 1e12, blends into the start's cost-to-go, 0.9994 of it: still target_missed, as the
  // docs say of fixed large costs)
  for (const double ic : {1e5, 1e6}) {
    INFO("infeasible cost " << ic);
    const auto s = dpems::solve(
        p, {250.0},
        {.final_state = FinalStateMethod::penalty, .infeasible_cost = ic, .threads = 1});
    CHECK(s.status == dpems::Status::target_unreachable);
  }
  // the reachable target of the docs' example stays optimal on the penalty method
  const auto ok =
      dpems::solve(fishery(), {250.0}, {.final_state = dpems::FinalStateMethod::penalty});
  CHECK(ok.status == dpems::Status::optimal);
  CHECK(ok.total_cost < 0);
}

namespace {
/// x0 steered by u in [-0.1, 0.1], x1 drifting up by 0.037 a stage: points at x1 = 1 have no
/// admissible control (every next state leaves the grid), and their marker spreads.
struct Drift {
  static constexpr std::size_t state_dim = 2, control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<2> step(const dpems::State<2>& x, const dpems::Control<1>& u, const Exogenous&,
                            const dpems::Stage&) const {
    return {{x[0] + u[0], x[1] + 0.037}, u[0] * u[0] + 0.01, true};
  }
};
}  // namespace

TEST_CASE("level set: a level that holds the marker of dead ends says so, not the target's width",
          "[final_state][session18]") {
  // u = 0 for 10 stages ends at (0.5, 0.87), inside the grid and the target; on 11 points of
  // x1 the marker of the points at x1 = 1 reaches x0's level (a trial's hint blamed the target's
  // width in state 0). The penalty method keeps the path.
  constexpr double inf = std::numeric_limits<double>::infinity();
  const dpems::Problem<Drift> p{
      .states = dpems::Grid<2>(Axis::uniform(0, 1, 21), Axis::uniform(0, 1, 11)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(-0.1, 0.1, 5)),
      .exogenous = std::vector<Drift::Exogenous>(10),
      .target = {{0.4, -inf}, {0.6, inf}}};
  const auto none = dpems::simulate(p, {0.5, 0.5}, std::vector<dpems::Control<1>>(10, {0.0}));
  REQUIRE(none.states.back()[1] < 1.0);
  const auto b = dpems::backward(p, {.threads = 1});
  REQUIRE(dpems::interpolate(p.states, b.level0.data(), {0.5, 0.5}) > 1e3);
  const auto s = dpems::solve(p, {0.5, 0.5}, {.threads = 1});
  CHECK_FALSE(s.status == dpems::Status::optimal);
  CHECK_THAT(s.message, Catch::Matchers::Contains("not a distance to the target") &&
                            Catch::Matchers::Contains("no admissible control") &&
                            Catch::Matchers::Contains("FinalStateMethod::penalty"));
  CHECK_THAT(s.message, !Catch::Matchers::Contains("grid cells wide"));
  const auto pen = dpems::solve(p, {0.5, 0.5}, {.final_state = FinalStateMethod::penalty});
  CHECK(pen.status == dpems::Status::optimal);
  // a level that is a distance gets no such note (21 points of x1)
  auto fine = p;
  fine.states = dpems::Grid<2>(Axis::uniform(0, 1, 21), Axis::uniform(0, 1, 21));
  const auto f = dpems::solve(fine, {0.5, 0.5}, {.threads = 1});
  CHECK(f.status == dpems::Status::optimal);
}

namespace {
/// x+ = x + u on integers, u = +2 infeasible above x = 7 (a derating): the boundary line's
/// search per control needs "too low" to be monotone in x, which this breaks.
struct Derated {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const Exogenous&,
                            const dpems::Stage&) const {
    return {{x[0] + u[0]}, u[0] * u[0] + 0.05 * x[0], !(x[0] > 7 && u[0] > 1)};
  }
};
}  // namespace

TEST_CASE(
    "boundary line: a control infeasible above some state is an error, not lines too "
    "narrow",
    "[final_state][session18]") {
  // a trial's lines came out 2 cells too high and its cost 3 % above brute force, `optimal`
  dpems::Problem<Derated> p{.states = dpems::Grid<1>(Axis::uniform(0, 12, 13)),
                            .controls = dpems::ControlGrid<1>(Axis::uniform(-2, 2, 5)),
                            .exogenous = std::vector<Derated::Exogenous>(8),
                            .target = {{10.0}, {11.0}}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}, {.final_state = FinalStateMethod::boundary_line}),
                    Catch::Matchers::Contains("boundary line, stage") &&
                        Catch::Matchers::Contains("u = (2)") &&
                        Catch::Matchers::Contains("it is infeasible") &&
                        Catch::Matchers::Contains("FinalStateMethod::level_set"));
  // the level set and the penalty solve it (from 0, +2 per stage reaches 10 by stage 5)
  for (const auto fs : {FinalStateMethod::level_set, FinalStateMethod::penalty}) {
    const auto s = dpems::solve(p, {0.0}, {.final_state = fs});
    CHECK(s.status == dpems::Status::optimal);
  }
}

namespace {
// A store bought at one price and sold at another, with a discharge limit near empty: u < 0 is
// infeasible below `limit` (infeasible below its line, which the boundary line supports).
struct LimitedStore {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = double;  // the price of a unit
  double limit = 0.15;
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u,
                            const double& price, const dpems::Stage&) const {
    if (u[0] < 0 && x[0] < limit) return {.feasible = false};
    return {.next = {x[0] + u[0]}, .cost = price * u[0], .feasible = true};
  }
};
}  // namespace

TEST_CASE("boundary line: a control infeasible below some state keeps the lines, as brute force",
          "[final_state][session20]") {
  // a trial's upper line fell to the target's edge (the search dropped u < 0, infeasible at the
  // box's lower end) and the cost came out twice the optimum, `optimal`. The grid holds every
  // state the controls reach from x0 (steps of 0.1 on a 0.05 grid), so brute force over the
  // control sequences is the DP's own optimum.
  std::mt19937 rng(20);
  std::uniform_real_distribution<double> price(0.5, 3.0);
  for (int trial = 0; trial < 20; ++trial) {
    INFO("trial " << trial);
    const std::size_t K = 4;
    std::vector<double> prices(K);
    for (auto& q : prices) q = price(rng);
    const double limit = 0.07 + 0.05 * static_cast<double>(trial % 6);  // between grid points
    dpems::Problem<LimitedStore> p{.model = {limit},
                                   .states = dpems::Grid<1>(Axis::uniform(0, 1, 21)),
                                   .controls = dpems::ControlGrid<1>(Axis::uniform(-0.3, 0.3, 7)),
                                   .exogenous = prices,
                                   .target = {{0.5}, {0.5}}};
    // brute force: 7^4 control sequences from 0.5, feasible and inside [0, 1], ending at 0.5
    double best = std::numeric_limits<double>::infinity();
    for (int code = 0; code < 7 * 7 * 7 * 7; ++code) {
      double x = 0.5, cost = 0;
      bool ok = true;
      for (std::size_t k = 0, c = static_cast<std::size_t>(code); k < K && ok; ++k, c /= 7) {
        const double u = -0.3 + 0.1 * static_cast<double>(c % 7);
        ok = !(u < 0 && x < limit) && x + u >= -1e-9 && x + u <= 1 + 1e-9;
        cost += prices[k] * u;
        x += u;
      }
      if (ok && std::abs(x - 0.5) < 1e-9) best = std::min(best, cost);
    }
    REQUIRE(std::isfinite(best));
    for (const auto fs : {FinalStateMethod::boundary_line, FinalStateMethod::level_set,
                          FinalStateMethod::penalty}) {
      INFO(dpems::to_string(fs));
      const auto s = dpems::solve(p, {0.5}, {.final_state = fs});
      CHECK(s.status == dpems::Status::optimal);
      CHECK(s.total_cost == Approx(best).margin(1e-9));
    }
  }
}

namespace {
/// x moves by u; the stage cost is 0.1 on grid points (multiples of 0.1) and up to 1.1 between
/// them, so the costs at grid points (and the automatic infeasible cost sampled there) are far
/// below those of paths that land between them.
struct Bumpy {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const Exogenous&,
                            const dpems::Stage&) const {
    const double d = std::abs(x[0] * 10 - std::round(x[0] * 10));  // 0 on grid points
    return {{x[0] + u[0]}, 0.1 + 2.0 * d, true};
  }
};
}  // namespace

TEST_CASE("penalty: a path that costs the infeasible cost or more is suboptimal, and said so",
          "[final_state][session22]") {
  // a trial's explicit infeasible cost of 0.15 below its 0.18 optimum gave 0.196, `optimal`,
  // with a message that blamed the grid: the clipped cost-to-go cannot tell such paths apart
  dpems::Problem<Bumpy> p{.model = {},
                          .states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                          .controls = dpems::ControlGrid<1>(Axis::uniform(0.05, 0.25, 3)),
                          .exogenous = std::vector<Bumpy::Exogenous>(4),
                          .target = {{0.55}, {0.65}}};
  // every control lands between grid points: the three stages after the first cost 1.1 each
  const auto s = dpems::solve(p, {0.0}, {.final_state = FinalStateMethod::penalty});
  REQUIRE(s.total_cost == Approx(2.4));
  CHECK(s.diagnostics.infeasible_cost < 2.4);  // automatic: sampled at grid points
  CHECK(s.status == dpems::Status::suboptimal);
  CHECK_THAT(s.message, Catch::Matchers::Contains("is at or above the infeasible cost") &&
                            Catch::Matchers::Contains("the automatic infeasible cost bounds") &&
                            Catch::Matchers::Contains("e.g. 24"));
  const auto e = dpems::solve(
      p, {0.0}, {.final_state = FinalStateMethod::penalty, .infeasible_cost = 1.5, .threads = 1});
  CHECK(e.status == dpems::Status::suboptimal);
  CHECK_THAT(e.message, Catch::Matchers::Contains("2.4 is at or above the infeasible cost 1.5") &&
                            Catch::Matchers::Contains("raise Options::infeasible_cost above"));
  // above the path's cost: optimal on this grid
  const auto h = dpems::solve(
      p, {0.0}, {.final_state = FinalStateMethod::penalty, .infeasible_cost = 30, .threads = 1});
  CHECK(h.status == dpems::Status::optimal);
  CHECK(h.total_cost == Approx(2.4));
}

TEST_CASE("penalty: a target missed because the penalty is below the cost of reaching it says so",
          "[final_state][session20]") {
  // a trial's infeasible_cost 0.5 ended far outside the target with the bare message
  dpems::Problem<LimitedStore> p{.model = {0.0},
                                 .states = dpems::Grid<1>(Axis::uniform(0, 1, 21)),
                                 .controls = dpems::ControlGrid<1>(Axis::uniform(-0.3, 0.3, 7)),
                                 .exogenous = std::vector<double>(4, 1.0),
                                 .target = {{0.9}, {1.0}}};
  // reaching the target costs 0.4 (0.5 -> 0.9 at price 1); a penalty of 0.1 is cheaper
  const auto s =
      dpems::solve(p, {0.5}, {.final_state = FinalStateMethod::penalty, .infeasible_cost = 0.1});
  REQUIRE(s.status == dpems::Status::target_missed);
  CHECK_THAT(s.message, Catch::Matchers::Contains("pays infeasible_cost (0.1)") &&
                            Catch::Matchers::Contains("raise Options::infeasible_cost"));
  // with the automatic penalty it reaches the target at its cost
  const auto a = dpems::solve(p, {0.5}, {.final_state = FinalStateMethod::penalty});
  CHECK(a.status == dpems::Status::optimal);
  CHECK(a.total_cost == Approx(0.4));
}

namespace {
/// A battery and an on/off engine: x+ = x - 0.04 (demand - u), fuel 0.1 + u + u^2 while on.
struct SocOnly {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = double;  // the demand
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const double& d,
                            const dpems::Stage&) const {
    return {{x[0] - 0.04 * (d - u[0])}, u[0] > 0 ? 0.1 + u[0] + u[0] * u[0] : 0.0, true};
  }
};
/// The same with the engine's on/off status as a second state (0 or 1, on its grid points),
/// which nothing depends on: a start costs nothing.
struct SocAndEngine {
  static constexpr std::size_t state_dim = 2, control_dim = 1;
  using Exogenous = double;
  dpems::StepResult<2> step(const dpems::State<2>& x, const dpems::Control<1>& u, const double& d,
                            const dpems::Stage& s) const {
    const auto r = SocOnly{}.step({x[0]}, u, d, s);
    return {{r.next[0], u[0] > 0 ? 1.0 : 0.0}, r.cost, true};
  }
};
}  // namespace

TEST_CASE(
    "penalty: a discrete state that nothing depends on changes nothing, the level set's "
    "edges do",
    "[final_state][session23]") {
  // A trial's hybrid with a 2-point engine state and no start cost: the penalty method gave
  // its SOC-only twin's optimum, the level set 0.4 % less at 61 SOC points (a state without a
  // target has a level term of 0 at its grid's edges, and on a 2-point axis every point is an
  // edge: docs/theory.md, "Level set")
  std::vector<double> demand(80);
  std::uint32_t r = 12345;
  for (auto& d : demand) {
    r = r * 1664525U + 1013904223U;
    d = static_cast<double>(r >> 8) / static_cast<double>(1U << 24);  // in [0, 1)
  }
  const double inf = std::numeric_limits<double>::infinity();
  const dpems::Problem<SocOnly> one{.states = dpems::Grid<1>(Axis::uniform(0.4, 0.7, 31)),
                                    .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
                                    .exogenous = demand,
                                    .target = {{0.54}, {0.56}}};
  const dpems::Problem<SocAndEngine> two{
      .states = dpems::Grid<2>(Axis::uniform(0.4, 0.7, 31), Axis::uniform(0, 1, 2)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
      .exogenous = demand,
      .target = {{0.54, -inf}, {0.56, inf}}};
  const auto differ = [](const auto& a, const auto& b) {
    std::size_t n = 0;
    for (std::size_t k = 0; k < a.controls.size(); ++k)
      n += a.controls[k][0] != b.controls[k][0] ? 1 : 0;
    return n;
  };
  for (const unsigned threads : {1U, 2U}) {
    const dpems::Options pen{.final_state = FinalStateMethod::penalty, .threads = threads};
    const auto a = dpems::solve(one, {0.55}, pen);
    const auto b = dpems::solve(two, {0.55, 0.0}, pen);
    REQUIRE(a.ok());
    REQUIRE(b.ok());
    CHECK(b.total_cost == Approx(a.total_cost).epsilon(1e-12));
    CHECK(differ(a, b) == 0);
  }
  // the level set (as documented): the engine state's edges make the target look narrower
  const auto a = dpems::solve(one, {0.55});
  const auto b = dpems::solve(two, {0.55, 0.0});
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  CHECK(differ(a, b) > 0);
}
