// The engine pipeline (what it computes): one arc evaluation for every pass and model form,
// targets with every final-state method, rounding that must not decide. Its failures and
// diagnostics: test_pipeline.cpp.

#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include <dpems/dpems.hpp>

#include "pipeline_models.hpp"

using dpems::Axis;
using dpems::FinalStateMethod;
using dpems::ForwardMode;
using pipelinemodels::storage_problem;
using pipelinemodels::VetoStorage;
using testmodels::None;

namespace {
constexpr FinalStateMethod kMethods1[] = {FinalStateMethod::level_set, FinalStateMethod::penalty,
                                          FinalStateMethod::boundary_line};
constexpr FinalStateMethod kMethods2[] = {FinalStateMethod::level_set, FinalStateMethod::penalty};
constexpr ForwardMode kModes[] = {ForwardMode::value, ForwardMode::policy};
}  // namespace

TEST_CASE(
    "a point-split model relying on the prepared veto gets the optimum of one that "
    "repeats it, in every pass",
    "[pipeline][veto]") {
  const auto relies = storage_problem<VetoStorage<false>>();
  const auto repeats = storage_problem<VetoStorage<true>>();
  for (const FinalStateMethod m : kMethods1)
    for (const ForwardMode f : kModes)
      for (const dpems::Kernel kern : {dpems::Kernel::automatic, dpems::Kernel::portable})
        for (const bool split : {true, false}) {
          const dpems::Options o{
              .final_state = m, .forward = f, .use_split = split, .kernel = kern};
          INFO("method " << dpems::to_string(m) << ", forward " << dpems::to_string(f) << ", split "
                         << split);
          const auto a = dpems::solve(relies, {0.4}, o);
          const auto b = dpems::solve(repeats, {0.4}, o);
          REQUIRE(b.ok());
          REQUIRE(a.status == b.status);
          CHECK(a.total_cost == b.total_cost);
          REQUIRE(a.controls.size() == b.controls.size());
          for (std::size_t k = 0; k < a.controls.size(); ++k) {
            CHECK(a.controls[k] == b.controls[k]);
            CHECK(a.controls[k][0] <= 0.5);  // never a vetoed control
          }
        }
  // simulate applies the veto too
  const std::vector<dpems::Control<1>> us(8, dpems::Control<1>{1.0});
  const auto sim = dpems::simulate(relies, {0.4}, us);
  CHECK(sim.status == dpems::Status::trajectory_infeasible);
  CHECK(sim.lost_at_stage == 0);
  CHECK_THAT(sim.message, Catch::Contains("simulate: expected a feasible arc at stage 0 (control "
                                          "(1) at state (0.4))") &&
                              Catch::Contains("vetoes the control") &&
                              Catch::Contains("Hint: simulate applies the controls as given"));
}

namespace {
/// x+ = x + 0.0731 u, cost u^2 + 0.01: next states land off the grid points.
struct OffGrid {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = None;
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const None&,
                            const dpems::Stage&) const {
    return {{x[0] + 0.0731 * u[0]}, u[0] * u[0] + 0.01, true};
  }
};
/// Two such storages, coupled through the cost.
struct OffGrid2 {
  static constexpr std::size_t state_dim = 2, control_dim = 2;
  using Exogenous = None;
  dpems::StepResult<2> step(const dpems::State<2>& x, const dpems::Control<2>& u, const None&,
                            const dpems::Stage&) const {
    return {{x[0] + 0.0731 * u[0], x[1] + 0.0517 * u[1] - 0.01 * u[0]},
            u[0] * u[0] + u[1] * u[1] + 0.1 * u[0] * u[1],
            true};
  }
};
}  // namespace

TEST_CASE("point targets are reached with every method, one state", "[pipeline][target]") {
  const dpems::Problem<OffGrid> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 41)),
                                  .controls = dpems::ControlGrid<1>(Axis::uniform(-1, 1, 21)),
                                  .exogenous = std::vector<None>(12),
                                  .target = {{0.555}, {0.555}}};
  const double half_cell = 0.5 / 40;
  for (const FinalStateMethod m : kMethods1)
    for (const ForwardMode f : kModes) {
      INFO("method " << dpems::to_string(m) << ", forward " << dpems::to_string(f));
      const auto s = dpems::solve(p, {0.2}, {.final_state = m, .forward = f});
      REQUIRE(s.status == dpems::Status::optimal);
      // within half a cell of the point (the target as the grid resolves it) plus the tolerance
      CHECK(std::abs(s.states.back()[0] - 0.555) <= half_cell * (1 + 2e-3));
    }
}

TEST_CASE("point targets are reached with every method, two states", "[pipeline][target]") {
  const dpems::Problem<OffGrid2> p{
      .states = dpems::Grid<2>(Axis::uniform(0, 1, 31), Axis::uniform(0, 1, 21)),
      .controls = dpems::ControlGrid<2>(Axis::uniform(-1, 1, 11), Axis::uniform(-1, 1, 11)),
      .exogenous = std::vector<None>(10),
      .target = {{0.6, 0.4}, {0.6, 0.4}}};
  for (const FinalStateMethod m : kMethods2)
    for (const ForwardMode f : kModes) {
      INFO("method " << dpems::to_string(m) << ", forward " << dpems::to_string(f));
      const auto s = dpems::solve(p, {0.3, 0.5}, {.final_state = m, .forward = f});
      REQUIRE(s.status == dpems::Status::optimal);
      CHECK(std::abs(s.states.back()[0] - 0.6) <= 0.5 / 30 * (1 + 2e-3));
      CHECK(std::abs(s.states.back()[1] - 0.4) <= 0.5 / 20 * (1 + 2e-3));
    }
}

namespace {
/// x+ = x + u - 1e-11: final states miss a grid-aligned target by rounding-sized amounts.
struct Drift {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = None;
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const None&,
                            const dpems::Stage&) const {
    return {{x[0] + u[0] - 1e-11}, u[0] * u[0], true};
  }
};
}  // namespace

TEST_CASE("the forward pass accepts what the backward pass reached: one target tolerance",
          "[pipeline][target]") {
  // a final state that misses the target by rounding (1e-9 of a cell) is inside it for both
  // passes, with every method
  const dpems::Problem<Drift> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                                .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.5, 6)),
                                .exogenous = std::vector<None>(3),
                                .target = {{0.6}, {0.8}}};
  for (const FinalStateMethod m : kMethods1)
    for (const ForwardMode f : kModes) {
      INFO("method " << dpems::to_string(m) << ", forward " << dpems::to_string(f));
      const auto s = dpems::solve(p, {0.0}, {.final_state = m, .forward = f});
      CHECK(s.status == dpems::Status::optimal);
      CHECK(s.states.back()[0] >= 0.6 - 1e-9);
      // the penalty takes the cheapest path, the one that ends 3e-11 below the target
      if (m == FinalStateMethod::penalty) CHECK(s.states.back()[0] == Approx(0.6).margin(1e-9));
    }
}

TEST_CASE("an unreachable target names where the best-effort path ends, with every method",
          "[pipeline][target]") {
  // from 0.0 the target [0.9, 1] needs 0.9 in 2 stages of at most 0.3
  const dpems::Problem<testmodels::Integrator> p{
      .states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.3, 4)),
      .exogenous = std::vector<None>(2),
      .target = {{0.9}, {1.0}}};
  for (const FinalStateMethod m : kMethods1)
    for (const ForwardMode f : kModes) {
      INFO("method " << dpems::to_string(m) << ", forward " << dpems::to_string(f));
      const auto s = dpems::solve(p, {0.0}, {.final_state = m, .forward = f});
      REQUIRE(s.status == dpems::Status::target_unreachable);
      CHECK(s.lost_at_stage == 2);  // the path runs to the end and stops short
      CHECK_THAT(s.message, Catch::Contains("best-effort path ends at ("));
      // the level set and the boundary lines know the direction: as close as it gets
      if (m != FinalStateMethod::penalty)
        CHECK_THAT(s.message, Catch::Contains("best-effort path ends at (0.6)"));
      CHECK(s.states.empty());  // no fabricated trajectory
    }
}

TEST_CASE("a control interpolated from corners that all hold it is exactly that control",
          "[pipeline][forward]") {
  // the cheapest control is u = (1, 1) everywhere: the policy blend must give exactly 1
  const dpems::Problem<OffGrid2> p{
      .states = dpems::Grid<2>(Axis::uniform(0, 3, 31), Axis::uniform(0, 3, 21)),
      .controls = dpems::ControlGrid<2>(Axis::uniform(-1, 1, 3), Axis::uniform(-1, 1, 3)),
      .exogenous = std::vector<None>(6)};
  struct Cheap1 : OffGrid2 {
    dpems::StepResult<2> step(const dpems::State<2>& x, const dpems::Control<2>& u, const None& w,
                              const dpems::Stage& s) const {
      auto r = OffGrid2::step(x, u, w, s);
      r.cost = (1 - u[0]) * (1 - u[0]) + (1 - u[1]) * (1 - u[1]);
      return r;
    }
  };
  const dpems::Problem<Cheap1> q{
      .states = p.states, .controls = p.controls, .exogenous = p.exogenous};
  const auto s = dpems::solve(q, {0.1234567, 0.7654321}, {.forward = ForwardMode::policy});
  REQUIRE(s.ok());
  for (const auto& u : s.controls) {
    CHECK(u[0] == 1.0);
    CHECK(u[1] == 1.0);
  }
}

TEST_CASE("reachability scores treat rounding-sized weights as zero", "[pipeline][forward]") {
  const dpems::Problem<testmodels::Integrator> p{
      .states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.3, 4)),
      .exogenous = std::vector<None>(2),
      .target = {{0.0}, {0.5}}};
  const auto b = dpems::backward(p, {.final_state = FinalStateMethod::penalty});
  REQUIRE(b.reachable(2, 5));
  REQUIRE_FALSE(b.reachable(2, 6));
  // 1e-12 of a cell towards the unreachable neighbour: fully reachable, exactly
  CHECK(dpems::detail::reach_score(b, 2, {0.5 + 1e-13}) == 1.0);
  CHECK(dpems::detail::reach_score(b, 2, {0.55}) == Approx(0.5));
}
