// Malformed input: every case throws with a message that says what was expected and what was got.

#include <catch2/catch.hpp>

#include <atomic>
#include <limits>

#include "models.hpp"

using namespace testmodels;
using Catch::Matchers::Contains;
using dpems::Axis;

namespace {
dpems::Problem<Integrator> good() {
  return {.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
          .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
          .exogenous = std::vector<None>(2),
          .target = {{1.0}, {1.0}}};
}
const double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

TEST_CASE("axis construction is validated", "[errors]") {
  CHECK_THROWS_WITH(Axis::breakpoints({0.0, 0.5, 0.5, 1.0}),
                    Contains("strictly increasing") && Contains("0.5 then 0.5 at index 2"));
  CHECK_THROWS_WITH(Axis::breakpoints({1.0, 0.0}), Contains("sort the breakpoints"));
  CHECK_THROWS_WITH(Axis::breakpoints({}), Contains("at least one breakpoint"));
  CHECK_THROWS_WITH(Axis::breakpoints({0.0, kNaN}), Contains("finite breakpoints"));
  CHECK_THROWS_WITH(Axis::uniform(1, 0, 5), Contains("expected lo < hi"));
  CHECK_THROWS_WITH(Axis::uniform(0, 1, 0), Contains("at least 1 point"));
  CHECK_THROWS_WITH(Axis::uniform(0, kNaN, 3), Contains("finite bounds"));
  CHECK_THROWS_WITH(Axis::with_step(0, 1, 0.3), Contains("whole multiple of step"));
  CHECK_THROWS_AS(Axis::uniform(1, 0, 5), dpems::InvalidInput);
  CHECK_THROWS_AS(Axis::uniform(1, 0, 5), std::invalid_argument);
}

TEST_CASE("problem validation names the broken part", "[errors]") {
  auto p = good();
  p.states = dpems::Grid<1>(Axis::uniform(0, 0, 1));
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}), Contains("at least 2 grid points on state axis 0"));

  p = good();
  p.exogenous.clear();
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}),
                    Contains("one sample per stage") && Contains("0 samples"));

  p = good();
  p.dt_s = {1.0, -1.0};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}),
                    Contains("positive finite stage durations") && Contains("-1 at index 1"));
  p.dt_s = {1.0, 1.0, 1.0};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}), Contains("1 value or one per stage (2)"));

  p = good();
  p.bounds = {{{0.8}, {0.2}}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}), Contains("lo <= hi on state 0"));
  p.bounds = {{{0.0}, {1.0}}, {{0.0}, {1.0}}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}), Contains("0, 1 or stages+1 (3) boxes"));
  p.bounds = {{{2.0}, {3.0}}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}), Contains("overlaps the state grid"));

  p = good();
  p.target = {{2.0}, {3.0}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}),
                    Contains("target that overlaps the grid") && Contains("extend the state grid"));
  p.target = {{0.9}, {0.1}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}), Contains("swap the target bounds"));
}

TEST_CASE("x0 outside the grid or non-finite is rejected before the backward pass", "[errors]") {
  const auto p = good();
  CHECK_THROWS_WITH(dpems::solve(p, {1.5}),
                    Contains("start state inside the grid") && Contains("got 1.5"));
  CHECK_THROWS_WITH(dpems::solve(p, {kNaN}), Contains("got nan"));
}

TEST_CASE("options are validated", "[errors]") {
  const auto p = good();
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}, {.infeasible_cost = -1}),
                    Contains("positive finite cost"));
  CHECK_THROWS_WITH(
      dpems::solve(p, {0.0}, {.infeasible_cost = std::numeric_limits<double>::infinity()}),
      Contains("MyInf"));
}

namespace {
struct NanModel : Integrator {
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const None& w,
                            const dpems::Stage& s) const {
    auto r = Integrator::step(x, u, w, s);
    if (s.index == 1 && std::abs(x[0] - 0.5) < 1e-9 && u[0] > 0.25 && u[0] < 0.35)
      r.cost = std::sqrt(-1.0 - x[0]);  // NaN, reported as feasible
    return r;
  }
};
/// The same with a per-point part (on AVX-512 machines the fused kernel's path).
struct NanPointModel : NanModel {
  struct Prepared {
    double u = 0;
  };
  struct PointData {
    double x = 0;
  };
  Prepared prepare(const dpems::Control<1>& u, const None&, const dpems::Stage&) const {
    return {u[0]};
  }
  PointData point_data(const dpems::State<1>& x, const dpems::Stage&) const { return {x[0]}; }
  dpems::StepResult<1> step_point(const dpems::State<1>& x, const PointData& d, const Prepared& p,
                                  const dpems::Stage& s) const {
    return NanModel::step({d.x + 0 * x[0]}, {p.u}, None{}, s);
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    return step_point(x, point_data(x, s), p, s);
  }
};
}  // namespace

TEST_CASE("a NaN from a feasible model step names stage, state and control", "[errors]") {
  // 601 points: three segments, so that two threads really share the stage
  dpems::Problem<NanModel> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 601)),
                             .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
                             .exogenous = std::vector<None>(3)};
  for (unsigned threads : {1U, 2U}) {
    CHECK_THROWS_WITH(dpems::solve(p, {0.0}, {.threads = threads}),
                      Contains("stage 1, state (0.5), control (0.3)") && Contains("cost = nan") &&
                          Contains("feasible = false"));
    CHECK_THROWS_AS(dpems::solve(p, {0.0}), dpems::RuntimeFailure);
  }
  static_assert(dpems::PointSplitModel<NanPointModel>);
  dpems::Problem<NanPointModel> q{
      .states = p.states, .controls = p.controls, .exogenous = p.exogenous};
  for (unsigned threads : {1U, 2U})
    CHECK_THROWS_WITH(dpems::solve(q, {0.0}, {.threads = threads}),
                      Contains("stage 1, state (0.5), control (0.3)") && Contains("cost = nan"));
}

TEST_CASE("a solve above the memory limit is refused with the estimate and the knobs", "[errors]") {
  const auto p = good();
  const auto est = dpems::estimate_memory(p);
  CHECK(est.total() > 0);
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}, {.memory_limit_bytes = 16}),
                    Contains("estimated peak memory within the limit of 16 bytes") &&
                        Contains("memory_limit_bytes"));
}

TEST_CASE("forward rejects a backward result of another problem or without cost tables",
          "[errors]") {
  const auto p = good();
  const auto b = dpems::backward(p);
  auto q = good();
  q.exogenous.resize(5);
  CHECK_THROWS_WITH(dpems::forward(q, b, {0.0}), Contains("backward result of this problem"));
  CHECK_THROWS_WITH(dpems::forward(p, b, {0.0}, {.forward = dpems::ForwardMode::value}),
                    Contains("got a result without them") && Contains("keep_cost_to_go"));
  // a kept tail is not enough for value-based forward, and the message says how much was kept
  const auto tail = dpems::backward(p, {.keep_last_stages = 2});
  CHECK_THROWS_WITH(dpems::forward(p, tail, {0.0}, {.forward = dpems::ForwardMode::value}),
                    Contains("got a result with the tables of the last 2 of " +
                             std::to_string(p.stages() + 1) + " stages") &&
                        Contains("forward = automatic"));
}

TEST_CASE("a set cancel flag stops the backward pass", "[errors]") {
  const auto p = good();
  std::atomic<bool> stop{true};
  CHECK_THROWS_AS(dpems::solve(p, {0.0}, {.cancel = &stop}), dpems::Cancelled);
}
