// Invariants: thread count, split vs monolithic, control vetoes, reuse of one backward pass.

#include <catch2/catch.hpp>
#include <limits>
#include <span>
#include <vector>

#include <dpems/eigen.hpp>

#include "models.hpp"

using namespace testmodels;
using dpems::Axis;

namespace {
template <class Model>
dpems::Problem<Model> tanks(std::size_t n, std::size_t nu, std::size_t stages) {
  return dpems::Problem<Model>{
      .states = dpems::Grid<2>(Axis::uniform(0, 1, n), Axis::uniform(0, 1, n)),
      .controls = dpems::ControlGrid<2>(Axis::uniform(0, 1, nu), Axis::uniform(0, 1, nu)),
      .exogenous = std::vector<None>(stages),
      .dt_s = {0.01},
      .target = {{0.5, 0.5}, {1.0, 1.0}}};
}

// a kept table as a vector, which Catch prints when a comparison fails
std::vector<double> vec(std::span<const double> t) { return {t.begin(), t.end()}; }

template <class B>
void require_identical(const B& a, const B& b) {
  REQUIRE(a.stages == b.stages);
  REQUIRE(a.cost.size() == b.cost.size());
  for (std::size_t k = 0; k < a.cost.size(); ++k) {
    REQUIRE(vec(a.cost[k]) == vec(b.cost[k]));  // bit for bit
    if (!a.level.empty()) REQUIRE(vec(a.level[k]) == vec(b.level[k]));
  }
  REQUIRE(a.cost == b.cost);
  REQUIRE(a.level == b.level);
  for (std::size_t k = 0; k < a.stages; ++k)
    for (std::size_t q = 0; q < a.states.size(); ++q)
      REQUIRE(a.control_index(k, q) == b.control_index(k, q));
  REQUIRE(a.reachable == b.reachable);
}
}  // namespace

TEST_CASE("results are bit-identical for 1, 2 and 3 threads", "[threads]") {
  const auto p = tanks<TwoTanksSplit>(31, 11, 120);
  for (auto method : {dpems::FinalStateMethod::level_set, dpems::FinalStateMethod::penalty}) {
    dpems::Options o{.final_state = method, .threads = 1, .keep_cost_to_go = true};
    const auto b1 = dpems::backward(p, o);
    REQUIRE(b1.diagnostics.threads == 1);
    o.threads = 2;
    const auto b2 = dpems::backward(p, o);
    REQUIRE(b2.diagnostics.threads == 2);
    o.threads = 3;
    const auto b3 = dpems::backward(p, o);
    require_identical(b1, b2);
    require_identical(b1, b3);
    const auto s1 = dpems::forward(p, b1, {0.0, 0.0}, o);
    const auto s2 = dpems::forward(p, b2, {0.0, 0.0}, o);
    CHECK(s1.total_cost == s2.total_cost);
    CHECK(s1.states == s2.states);
    CHECK(b1.diagnostics.evaluations == b2.diagnostics.evaluations);
    CHECK(b1.diagnostics.infeasible_arcs == b2.diagnostics.infeasible_arcs);
  }
}

TEST_CASE("a split model gives the same result as the monolithic one", "[split]") {
  const auto mono = tanks<TwoTanks>(21, 11, 100);
  const auto split = tanks<TwoTanksSplit>(21, 11, 100);
  static_assert(!dpems::SplitModel<TwoTanks>);
  static_assert(dpems::SplitModel<TwoTanksSplit>);
  const dpems::Options o{.keep_cost_to_go = true};
  const auto bm = dpems::backward(mono, o);
  const auto bs = dpems::backward(split, o);
  dpems::Options no_split = o;
  no_split.use_split = false;
  const auto bn = dpems::backward(split, no_split);
  require_identical(bm, bs);
  require_identical(bm, bn);
}

namespace {
/// A point-split model; its point data as a function of the state only, or of state and stage.
struct PointBase {
  static constexpr std::size_t state_dim = 2;
  static constexpr std::size_t control_dim = 1;
  using Exogenous = None;
  struct Prepared {
    double u = 0;
  };
  struct PointData {
    double gain = 0, cost = 0;
  };
  static PointData data_at(const dpems::State<2>& x) {
    return {0.05 * (1.0 + x[0] * x[0] + 0.5 * x[1]), 0.1 * x[0] * x[1]};
  }
  Prepared prepare(const dpems::Control<1>& u, const None&, const dpems::Stage&) const {
    return {u[0] - 0.5};
  }
  dpems::StepResult<2> step_point(const dpems::State<2>& x, const PointData& d, const Prepared& p,
                                  const dpems::Stage&) const {
    return {{x[0] + d.gain * p.u, x[1] - 0.5 * d.gain * p.u}, p.u * p.u + d.cost, true};
  }
  dpems::StepResult<2> step_prepared(const dpems::State<2>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    return step_point(x, data_at(x), p, s);
  }
  dpems::StepResult<2> step(const dpems::State<2>& x, const dpems::Control<1>& u, const None& w,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};
struct PointPerStage : PointBase {
  PointData point_data(const dpems::State<2>& x, const dpems::Stage&) const { return data_at(x); }
};
struct PointStageFree : PointBase {
  PointData point_data(const dpems::State<2>& x) const { return data_at(x); }
};
}  // namespace

TEST_CASE("stage-free point data, computed once per point, equal per-stage ones on 1 and 2 threads",
          "[split]") {
  static_assert(dpems::PointSplitModel<PointPerStage> && dpems::PointSplitModel<PointStageFree>);
  static_assert(!dpems::StageFreePointData<PointPerStage>);
  static_assert(dpems::StageFreePointData<PointStageFree>);
  // 601 x 5 points: three segments per row (the last one partial), several rows
  const auto make = [](auto model) {
    return dpems::Problem<decltype(model)>{
        .states = dpems::Grid<2>(Axis::uniform(0, 1, 601), Axis::uniform(0, 1, 5)),
        .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
        .exogenous = std::vector<None>(12),
        .target = {{0.4, 0.0}, {0.6, 1.0}}};
  };
  const auto per_stage = make(PointPerStage{});
  const auto stage_free = make(PointStageFree{});
  for (unsigned threads : {1U, 2U}) {
    const dpems::Options o{.threads = threads, .keep_cost_to_go = true};
    const auto a = dpems::backward(per_stage, o);
    const auto b = dpems::backward(stage_free, o);
    require_identical(a, b);
    REQUIRE(a.diagnostics.kernel == b.diagnostics.kernel);
    // the kept point data are counted
    CHECK(b.diagnostics.memory.workspace >=
          a.diagnostics.memory.workspace + 601 * 5 * sizeof(PointBase::PointData));
  }
}

namespace {
// Controls above 0.5 are infeasible: vetoed once per stage in `prepare`, or per point in `step`.
struct Capped : Integrator {
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const None& w,
                            const dpems::Stage& s) const {
    auto r = Integrator::step(x, u, w, s);
    r.feasible = u[0] <= 0.5;
    return r;
  }
};
struct CappedSplit : Capped {
  struct Prepared {
    double u = 0;
    bool feasible = true;
  };
  Prepared prepare(const dpems::Control<1>& u, const None&, const dpems::Stage&) const {
    return {u[0], u[0] <= 0.5};
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage&) const {
    return {{x[0] + p.u}, p.u * p.u, true};
  }
};
}  // namespace

TEST_CASE("a prepared control with feasible = false is skipped for every state", "[split]") {
  auto make = [](auto model) {
    return dpems::Problem<decltype(model)>{
        .states = dpems::Grid<1>(Axis::uniform(0, 2, 21)),
        .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
        .exogenous = std::vector<None>(4),
        .target = {{1.5}, {2.0}}};
  };
  const auto a = dpems::solve(make(Capped{}), {0.0});
  const auto b = dpems::solve(make(CappedSplit{}), {0.0});
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  CHECK(a.total_cost == b.total_cost);
  for (const auto& u : b.controls) CHECK(u[0] <= 0.5);
  // vetoed controls are not evaluated: 6 of 11 controls remain
  const auto bb = dpems::backward(make(CappedSplit{}));
  CHECK(bb.diagnostics.evaluations == 21 * 6 * 4);
}

TEST_CASE("one backward pass serves forward simulations from many start states", "[forward]") {
  dpems::Problem<Integrator> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                               .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
                               .exogenous = std::vector<None>(2),
                               .target = {{1.0}, {1.0}}};
  const dpems::Options o{.keep_cost_to_go = true};
  const auto b = dpems::backward(p, o);
  for (double x0 : {0.0, 0.2, 0.4, 0.6}) {
    const auto s = dpems::forward(p, b, {x0}, o);
    REQUIRE(s.ok());
    // optimum: split the remaining distance evenly over the two stages
    const double d = 1.0 - x0;
    CHECK(s.total_cost == Approx(2 * (d / 2) * (d / 2)).margin(1e-12));
    const auto sv = dpems::forward(p, b, {x0}, {.forward = dpems::ForwardMode::value});
    CHECK(sv.total_cost == Approx(s.total_cost).margin(1e-12));
  }
}

TEST_CASE("a kept tail of cost tables makes the forward pass value-based over it", "[forward]") {
  const auto p = tanks<TwoTanksSplit>(31, 11, 120);
  const std::size_t K = p.stages(), table = p.states.size() * sizeof(double) * 2;
  const dpems::State<2> x0{0.2, 0.3};
  dpems::Options all{.forward = dpems::ForwardMode::value};
  const auto sv = dpems::solve(p, x0, all);
  REQUIRE(sv.ok());
  REQUIRE(sv.diagnostics.value_forward_stages == K);

  // the whole tail kept: the same trajectory as value-based forward
  dpems::Options tail_all;
  tail_all.keep_last_stages = K + 1;
  const auto bt = dpems::backward(p, tail_all);
  REQUIRE(bt.has_cost_tables());
  const auto st = dpems::forward(p, bt, x0, tail_all);
  REQUIRE(st.diagnostics.value_forward_stages == K);
  REQUIRE(st.total_cost == sv.total_cost);

  // 10 stages kept: exactly those are value-based, and the memory estimate counts 10 tables
  dpems::Options tail10;
  tail10.keep_last_stages = 10;
  const auto b10 = dpems::backward(p, tail10);
  REQUIRE_FALSE(b10.has_cost_tables());
  REQUIRE(b10.has_cost_table(K));
  REQUIRE(b10.has_cost_table(K - 9));
  REQUIRE_FALSE(b10.has_cost_table(K - 10));
  // (on this problem the policy path leaves the reachable set early, and 10 stages cannot
  // bring it back: the status is target_missed, but the trajectory is complete)
  const auto s10 = dpems::forward(p, b10, x0, tail10);
  REQUIRE(s10.states.size() == K + 1);
  REQUIRE(s10.diagnostics.value_forward_stages == 10);
  dpems::Options none;
  none.keep_last_stages = 0;
  // (the cost and the level tables are one block each, rounded up to 64 bytes)
  const std::size_t kept10 =
      dpems::estimate_memory(p, tail10).cost_tables - dpems::estimate_memory(p, none).cost_tables;
  REQUIRE(kept10 >= 10 * table);
  REQUIRE(kept10 < 10 * table + 2 * 64);
  // the last 10 controls are the value-based choices from where the policy path left off:
  // recomputed here from the kept tables (level set: strictly inside, then within the
  // tolerance, then the smallest level)
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (std::size_t k = K - 10; k < K; ++k) {
    double best[3] = {kInf, kInf, kInf};
    std::size_t arg[3] = {0, 0, 0};
    bool have[3] = {false, false, false};
    for (std::size_t c = 0; c < p.controls.size(); ++c) {
      const auto r = p.model.step(s10.states[k], p.controls.control(c), None{}, p.stage(k));
      if (!r.feasible || !p.states.axis(0).contains(r.next[0]) ||
          !p.states.axis(1).contains(r.next[1]))
        continue;
      const double j = r.cost + dpems::interpolate(p.states, b10.cost[k + 1].data(), r.next);
      const double l = dpems::interpolate(p.states, b10.level[k + 1].data(), r.next);
      const double key[3] = {l <= 0 ? j : kInf, l <= b10.target_tolerance ? j : kInf, l};
      for (int t = 0; t < 3; ++t)
        if (key[t] < best[t]) best[t] = key[t], arg[t] = c, have[t] = true;
    }
    const std::size_t want = have[0] ? arg[0] : (have[1] ? arg[1] : arg[2]);
    REQUIRE(p.controls.control(want) == s10.controls[k]);
  }

  // solve() with a memory limit that holds only part of the tables keeps a tail by itself
  dpems::Options lean;
  lean.memory_limit_bytes = 1 << 20;
  const auto sl = dpems::solve(p, x0, lean);
  REQUIRE(sl.states.size() == K + 1);
  CHECK(sl.diagnostics.value_forward_stages > 0);
  CHECK(sl.diagnostics.value_forward_stages < K);
  CHECK(sl.diagnostics.value_forward_stages == (lean.memory_limit_bytes / 2) / table);
}

TEST_CASE("the control map is stored with the smallest index type", "[memory]") {
  auto width = [](std::size_t nu) {
    dpems::Problem<Integrator> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 5)),
                                 .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, nu)),
                                 .exogenous = std::vector<None>(3)};
    const auto b = dpems::backward(p);
    CHECK(b.diagnostics.control_map_bytes == 5 * 3 * b.diagnostics.index_bytes);
    // the estimate counts the map's block as allocated: rounded up to 64 bytes
    CHECK(dpems::estimate_memory(p).control_maps ==
          (b.diagnostics.control_map_bytes + 63) / 64 * 64);
    return b.diagnostics.index_bytes;
  };
  CHECK(width(256) == 1);
  CHECK(width(257) == 2);
  CHECK(width(70000) == 4);
}

TEST_CASE("Eigen views of a solution and of a cost-to-go table", "[eigen]") {
  const auto p = tanks<TwoTanksSplit>(11, 5, 200);
  const dpems::Options o{.keep_cost_to_go = true};
  const auto b = dpems::backward(p, o);
  const auto s = dpems::forward(p, b, {0.0, 0.0}, o);
  const Eigen::MatrixXd X = dpems::states_matrix(s);
  REQUIRE(X.rows() == 201);
  REQUIRE(X.cols() == 2);
  CHECK(X(200, 1) == s.states[200][1]);
  CHECK(dpems::controls_matrix(s).rows() == 200);
  const auto J = dpems::cost_to_go_map(b, 3);
  CHECK(J(4, 7) == b.cost[3][4 + 7 * 11]);
  CHECK_THROWS_WITH(dpems::cost_to_go_map(dpems::backward(p), 3),
                    Catch::Contains("keep_cost_to_go"));
}
