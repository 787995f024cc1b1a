// Malformed input: every case throws with a message that says what was expected and what was got.

#include <catch2/catch.hpp>

#include <atomic>
#include <limits>

#include "models.hpp"

using namespace testmodels;
using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;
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
  CHECK_THROWS_WITH(Axis::uniform(0, 1, 1),
                    Contains("expected at least 2 points to span [0, 1] (one point only where "
                             "lo == hi), got n = 1"));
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
  CHECK_THROWS_WITH(
      dpems::solve(p, {0.0}),
      Contains("1 value or one per stage (2: the stages are the exogenous samples)") &&
          Contains("exogenous needs that many samples"));

  p = good();
  p.bounds = {{{0.8}, {0.2}}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}), Contains("lo <= hi on state 0"));
  p.bounds = {{{0.0}, {1.0}}, {{0.0}, {1.0}}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}),
                    Contains("0, 1 or stages+1 boxes (3; the stages are the exogenous"));
  p.bounds = {{{2.0}, {3.0}}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}), Contains("overlaps the state grid"));

  p = good();
  p.target = {{2.0}, {3.0}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}),
                    Contains("target that overlaps the grid") && Contains("extend the state grid"));
  p.target = {{0.9}, {0.1}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}), Contains("swap the target bounds"));
  // a NaN bound is not a swap: the hint names the infinities that leave a state free
  p.target = {{kNaN}, {1.0}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}),
                    Contains("lo = nan, hi = 1") && Contains("-inf and +inf") && !Contains("swap"));
  // inside the grid but outside the final stage's bounds: out of reach on every grid
  p = good();
  p.bounds = {{{0.0}, {1.0}}, {{0.0}, {1.0}}, {{0.0}, {0.5}}};
  p.target = {{0.8}, {0.9}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}),
                    Contains("Problem::target: expected a target that overlaps the final stage's "
                             "bounds on state 0, got [0.8, 0.9] vs bounds [0, 0.5] at stage 2"));
  p.target = {{0.4}, {0.9}};  // overlapping them: fine
  CHECK(dpems::solve(p, {0.0}).status == dpems::Status::optimal);
}

namespace {
/// A terminal cost that is infinite beyond x = 0.5, where the final bounds end.
struct CappedEnd : Integrator {
  double terminal_cost(const dpems::State<1>& x) const {
    return x[0] > 0.5 ? std::numeric_limits<double>::infinity() : x[0];
  }
};
}  // namespace

TEST_CASE("the terminal cost is asked only inside the final bounds", "[errors]") {
  dpems::Problem<CappedEnd> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                              .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
                              .exogenous = std::vector<None>(2),
                              .bounds = {{{0.0}, {1.0}}, {{0.0}, {1.0}}, {{0.0}, {0.5}}},
                              .target = {{0.0}, {1.0}}};
  const auto s = dpems::solve(p, {0.0});
  CHECK(s.status == dpems::Status::optimal);
  CHECK(s.total_cost == Approx(0.0));  // stay at 0: no stage cost, terminal cost 0
  // without the bounds the infinite terminal cost is reached on the grid: refused
  p.bounds.clear();
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}),
                    Contains("expected a finite terminal cost, got inf at state (0.6)") &&
                        Contains("inside the final bounds"));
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

// A trial's penalty below the cost of reaching the target: the grid drops every path, and
// the message now says which setting drops them; a coarse grid's lost path gets its own hint.
TEST_CASE("an unreachable target says what to try, per final-state method", "[errors]") {
  auto p = good();  // from 0 to the target 1 in two steps: at least 0.5 (two steps of 0.5)
  // the forward still finds a path (0.6 + 0.4): suboptimal, and the penalty is named
  const auto s = dpems::solve(
      p, {0.0}, {.final_state = dpems::FinalStateMethod::penalty, .infeasible_cost = 0.1});
  CHECK(s.status == dpems::Status::suboptimal);
  CHECK_THAT(s.message, Contains("the penalty method's infeasible cost (0.1) is below this "
                                 "path's cost: raise Options::infeasible_cost"));
  const auto ok = dpems::solve(
      p, {0.0}, {.final_state = dpems::FinalStateMethod::penalty, .infeasible_cost = 10});
  CHECK(ok.status == dpems::Status::optimal);
  CHECK(ok.total_cost == Approx(0.5));
  // the level set: the target lies beyond what two steps of at most 0.2 reach
  p.controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.2, 3));
  const auto far = dpems::solve(p, {0.0});
  CHECK(far.status == dpems::Status::target_unreachable);
  CHECK_THAT(far.message, Contains("refine the grid there") &&
                              Contains("try FinalStateMethod::penalty") &&
                              Contains("the level set loses"));
  const auto farp = dpems::solve(
      p, {0.0}, {.final_state = dpems::FinalStateMethod::penalty, .infeasible_cost = 0.1});
  CHECK(farp.status == dpems::Status::target_unreachable);
  CHECK_THAT(farp.message, Contains("infeasible cost (0.1): raise Options::infeasible_cost") &&
                               Contains("if both fail, the target is out of reach"));
}

// A trial's level set on a coarse grid reported `optimal` 30 % above the exact optimum, its
// only sign an 8 % gap between total_cost and start_cost. The message now says so.
TEST_CASE("an optimum far from its grid's cost-to-go says the grid is coarse", "[errors]") {
  const auto lq = [](std::size_t points) {
    return dpems::Problem<LinearQuadratic>{
        .states = dpems::Grid<1>(Axis::uniform(-1, 1, points)),
        .controls = dpems::ControlGrid<1>(Axis::uniform(-1, 1, 21)),
        .exogenous = std::vector<None>(10)};
  };
  const auto coarse = dpems::solve(lq(5), {0.7});
  const auto fine = dpems::solve(lq(401), {0.7});
  REQUIRE(coarse.status == dpems::Status::optimal);
  REQUIRE(fine.status == dpems::Status::optimal);
  const double gap = std::abs(coarse.total_cost - coarse.diagnostics.start_cost) /
                     std::max(coarse.total_cost, coarse.diagnostics.start_cost);
  INFO("coarse " << coarse.total_cost << " start " << coarse.diagnostics.start_cost << " fine "
                 << fine.total_cost << " gap " << gap);
  CHECK(gap > 0.03);
  CHECK_THAT(coarse.message, Contains("optimal on this grid, but its cost") &&
                                 Contains("the grid is coarse for this problem"));
  CHECK(fine.message == "optimal");                   // 401 points: the two agree to 0.01 %
  CHECK(coarse.total_cost > fine.total_cost * 1.05);  // and the coarse optimum was 6.5 % high
}

namespace {
// a split model whose plain step charges twice the cost of its split form (a user's slip:
// the engine runs only the split form, so the two would never be compared)
struct TwiceInStep {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  struct Exogenous {
    double price = 1;
  };
  bool consistent = false;
  std::size_t only_stage = 99;  // < 99: step differs at that stage only
  struct Prepared {
    double u, price;
  };
  Prepared prepare(const dpems::Control<1>& u, const Exogenous& w, const dpems::Stage&) const {
    return {u[0], w.price};
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage&) const {
    return {.next = {x[0] + p.u}, .cost = p.price * p.u * p.u, .feasible = true};
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u,
                            const Exogenous& w, const dpems::Stage& s) const {
    auto r = step_prepared(x, prepare(u, w, s), s);
    if (!consistent && (only_stage == 99 || s.index == only_stage)) r.cost += 1;
    return r;
  }
};
dpems::Problem<TwiceInStep> twice_problem(bool consistent, double price) {
  return {.model = {consistent},
          .states = dpems::Grid<1>(Axis::uniform(0, 1, 21)),
          .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.5, 11)),
          .exogenous = std::vector<TwiceInStep::Exogenous>(4, {price}),
          .target = {.lo = {1.0}, .hi = {1.0}}};
}
}  // namespace

TEST_CASE("a split model whose step and split form disagree is refused", "[errors][session14]") {
  CHECK(dpems::solve(twice_problem(true, 1), {0.0}).ok());
  CHECK_THROWS_WITH(dpems::solve(twice_problem(false, 1), {0.0}),
                    Contains("model: expected step() and the split form to give the same arc") &&
                        Contains("at stage 0, state (0), control (0): step() cost 1") &&
                        Contains("the split form cost 0") &&
                        Contains("Options::use_split = false"));
  // with use_split = false only step runs: nothing to compare
  dpems::Options o;
  o.use_split = false;
  CHECK(dpems::solve(twice_problem(false, 1), {0.0}, o).ok());
  // a disagreement at one stage between the first, middle and last (stage 1 of 4) is seen
  // through the arc sampled at every stage
  auto one = twice_problem(false, 1);
  one.model.only_stage = 1;
  CHECK_THROWS_WITH(dpems::solve(one, {0.0}), Contains("at stage 1, state ("));
}

TEST_CASE("forward refuses a backward result of other exogenous data of the same size",
          "[errors][session14]") {
  const auto cheap = twice_problem(true, 1), dear = twice_problem(true, 3);
  dpems::Options o;
  o.keep_cost_to_go = true;
  const auto b = dpems::backward(dear, o);
  CHECK_NOTHROW(dpems::forward(dear, b, {0.0}, o));
  CHECK_THROWS_WITH(dpems::forward(cheap, b, {0.0}, o),
                    Contains("forward: expected a backward result of this problem") &&
                        Contains("model gives other arcs") && Contains("run backward() again"));
  // a price changed at one stage only (not the first, middle or last of 4)
  auto one = dear;
  one.exogenous[1].price = 2;
  CHECK_THROWS_WITH(dpems::forward(one, b, {0.0}, o), Contains("model gives other arcs"));
  // another target with the same sizes
  auto other = dear;
  other.target = {.lo = {0.9}, .hi = {1.0}};
  CHECK_THROWS_WITH(dpems::forward(other, b, {0.0}, o), Contains("target differ"));
}

namespace {
// 22 controls of which only the first two are not vetoed (a trial's model vetoed 10 of 22):
// the per-stage sample of arc_hash must find one of those two
struct MostlyVetoed {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  struct Exogenous {
    double price = 1;
  };
  struct Prepared {
    double u, price;
    bool feasible;
  };
  Prepared prepare(const dpems::Control<1>& u, const Exogenous& w, const dpems::Stage&) const {
    return {u[0], w.price, u[0] < 0.05 && w.price >= 0};  // (NaN: false)
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage&) const {
    return {.next = {x[0] + p.u}, .cost = p.price * (1.0 + p.u), .feasible = true};
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u,
                            const Exogenous& w, const dpems::Stage& s) const {
    const Prepared p = prepare(u, w, s);
    auto r = step_prepared(x, p, s);
    r.feasible = p.feasible;
    return r;
  }
};
}  // namespace

TEST_CASE("forward notices other data at any stage where most controls are vetoed",
          "[errors][session16]") {
  const dpems::Problem<MostlyVetoed> p{.states = dpems::Grid<1>(Axis::uniform(0, 2, 41)),
                                       .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 22)),
                                       .exogenous = std::vector<MostlyVetoed::Exogenous>(40),
                                       .target = {.lo = {0.0}, .hi = {2.0}}};
  const auto b = dpems::backward(p);
  CHECK_NOTHROW(dpems::forward(p, b, {0.0}));
  for (std::size_t k = 0; k < p.stages(); ++k) {
    INFO("price changed at stage " << k);
    auto q = p;
    q.exogenous[k].price = 1.5;
    CHECK_THROWS_WITH(
        dpems::forward(q, b, {0.0}),
        Contains("model gives other arcs") &&
            Contains("(its arcs or bounds differ at stage " + std::to_string(k) + ")"));
  }
  // the refusal names the stages that differ (a trial asked which one), the first 8
  auto two = p;
  two.exogenous[3].price = two.exogenous[17].price = 2;
  CHECK_THROWS_WITH(dpems::forward(two, b, {0.0}), Contains("differ at stages 3 and 17)"));
  auto many = p;
  for (std::size_t k = 20; k < 30; ++k) many.exogenous[k].price = 2;
  CHECK_THROWS_WITH(dpems::forward(many, b, {0.0}),
                    Contains("differ at stages 20, 21, 22, 23, 24, 25, 26, 27 and 2 more)"));
  // other bounds at one stage (a trial's passed, and its path broke at stage 87)
  auto bounded = p;
  bounded.bounds.assign(p.stages() + 1, dpems::Box<1>{{0.0}, {2.0}});
  bounded.bounds[12] = {{0.0}, {1.0}};
  CHECK_THROWS_WITH(dpems::forward(bounded, b, {0.0}),
                    Contains("(its arcs or bounds differ at stage 12)"));
  bounded.bounds[12] = {{0.0}, {2.0}};
  CHECK_NOTHROW(dpems::forward(bounded, b, {0.0}));  // the same bounds, written out
  bounded.bounds.back() = {{0.0}, {1.5}};
  CHECK_THROWS_WITH(dpems::forward(bounded, b, {0.0}),
                    Contains("(its terminal cost or final bounds differ)"));
}

namespace {
// a parameter that only the terminal cost uses
struct Priced : MostlyVetoed {
  double end_price = 1;
  double terminal_cost(const dpems::State<1>& x) const { return end_price * (2.0 - x[0]); }
};
}  // namespace

TEST_CASE("forward refuses a backward result of another terminal cost", "[errors][session17]") {
  // a trial's parameter used only by terminal_cost: forward took the old result as optimal
  dpems::Problem<Priced> p{.states = dpems::Grid<1>(Axis::uniform(0, 2, 41)),
                           .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 22)),
                           .exogenous = std::vector<Priced::Exogenous>(40),
                           .target = {.lo = {0.0}, .hi = {2.0}}};
  const auto b = dpems::backward(p);
  CHECK_NOTHROW(dpems::forward(p, b, {0.0}));
  auto q = p;
  q.model.end_price = 1.5;
  CHECK_THROWS_WITH(dpems::forward(q, b, {0.0}),
                    Contains("model gives other arcs or terminal costs") &&
                        Contains("(its terminal cost or final bounds differ)") &&
                        !Contains("differ at stage"));
}

TEST_CASE("an unreachable target names the stage where no control is admissible",
          "[errors][session16]") {
  // a trial's NaN in one stage's exogenous input: the model's feasibility test on it is false
  // for every control, every path breaks there, and the hint said to refine the grid
  dpems::Problem<MostlyVetoed> p{.states = dpems::Grid<1>(Axis::uniform(0, 2, 41)),
                                 .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 22)),
                                 .exogenous = std::vector<MostlyVetoed::Exogenous>(40),
                                 .target = {.lo = {0.0}, .hi = {2.0}}};
  CHECK(dpems::solve(p, {0.0}).ok());
  p.exogenous[17].price = std::numeric_limits<double>::quiet_NaN();
  for (const auto m : {dpems::FinalStateMethod::level_set, dpems::FinalStateMethod::penalty}) {
    dpems::Options o;
    o.final_state = m;
    const auto s = dpems::solve(p, {0.0}, o);
    INFO(s.message);
    CHECK(s.status == dpems::Status::target_unreachable);
    CHECK_THAT(s.message, Contains("at stage 17 no grid point has any admissible control") &&
                              Contains("exogenous input of stage 17"));
    CHECK(s.diagnostics.admissible_arcs.size() == 40);
    CHECK(s.diagnostics.admissible_arcs[17] == 0);
    CHECK(s.diagnostics.admissible_arcs[16] > 0);
    // where the best-effort path breaks before that stage is arbitrary, and said to be
    const bool says_little =
        s.message.find("which says little: no path passes stage 17") != std::string::npos;
    CHECK(says_little == (s.lost_at_stage < 17));
  }
  // the boundary line admits only arcs between the next stage's lines: every stage before 17
  // has none too, and the message names 17 without counting them (it said "nor at 17 other
  // stages")
  {
    dpems::Options o;
    o.final_state = dpems::FinalStateMethod::boundary_line;
    const auto s = dpems::solve(p, {0.0}, o);
    INFO(s.message);
    CHECK(s.status == dpems::Status::target_unreachable);
    CHECK_THAT(s.message, Contains("at stage 17 no grid point has any admissible control") &&
                              !Contains("other stages"));
  }
  // without a dead stage the message says nothing of one
  p.exogenous[17].price = 1;
  p.target = {.lo = {1.9}, .hi = {2.0}};
  p.controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.01, 2));
  const auto far = dpems::solve(p, {0.0});
  CHECK(far.status == dpems::Status::target_unreachable);
  CHECK_THAT(far.message,
             !Contains("no grid point has any admissible control") && !Contains("says little"));
  // the target out of reach: stage 0's reaching points and x0 first (a trial got grid advice
  // first, and the target's range only at the end)
  CHECK_THAT(far.message, Contains("Hint: at stage 0 only grid points in [") &&
                              Contains("reach the target, and x0 is 0; if x0 should reach it, "));
  // a dead stage is the whole story: none of the level set's marker or grid advice after it
  p.exogenous[17].price = std::numeric_limits<double>::quiet_NaN();
  const auto dead = dpems::solve(p, {0.0});
  CHECK_THAT(dead.message, Contains("no target or method lets a path through it") &&
                               !Contains("marker") && !Contains("FinalStateMethod::penalty"));
  // ... and without a target the message speaks of none
  p.target = {};
  const auto none = dpems::solve(p, {0.0});
  CHECK(none.status == dpems::Status::target_unreachable);
  CHECK_THAT(none.message, StartsWith("no path from x0 = (0) lasts to the end of the horizon") &&
                               !Contains("target cannot"));
}

// A trial's start where every control is infeasible: the message said the path breaks at
// stage 0 and that x0's level is 8e9, not that nothing is admissible at x0.
struct HotAbove {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const Exogenous&,
                            const dpems::Stage&) const {
    return {.next = {x[0] - u[0]}, .cost = u[0], .feasible = x[0] < 1.5};
  }
};

TEST_CASE("a start where no control is admissible says so", "[errors][session19]") {
  const dpems::Problem<HotAbove> p{.states = dpems::Grid<1>(Axis::uniform(0, 2, 21)),
                                   .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.1, 3)),
                                   .exogenous = std::vector<HotAbove::Exogenous>(10),
                                   .target = {.lo = {0.0}, .hi = {1.0}}};
  CHECK(dpems::solve(p, {1.0}).ok());
  for (const auto m : {dpems::FinalStateMethod::level_set, dpems::FinalStateMethod::penalty}) {
    dpems::Options o;
    o.final_state = m;
    const auto s = dpems::solve(p, {1.8}, o);
    INFO(s.message);
    CHECK(s.status == dpems::Status::target_unreachable);
    CHECK_THAT(s.message, Contains("breaks at stage 0") &&
                              Contains("Hint: no control is admissible at x0 itself") &&
                              !Contains("marker") && !Contains("refine"));
  }
}

TEST_CASE("an infeasible start names the state and its bounds", "[errors][session14]") {
  auto p = twice_problem(true, 1);
  p.bounds = {dpems::Box<1>{{0.2}, {1.0}}};
  const auto s = dpems::solve(p, {0.1});
  CHECK(s.status == dpems::Status::infeasible_start);
  CHECK_THAT(s.message,
             Contains("state 0 0.1 outside [0.2, 1]") && Contains("widen the stage-0 bounds"));
}

namespace {
// a NaN from the state-independent part: prepare divides by zero for one control at stage 1
struct NanPrepareModel : Integrator {
  struct Prepared {
    double u = 0, scale = 1;
  };
  Prepared prepare(const dpems::Control<1>& u, const None&, const dpems::Stage& s) const {
    const double den = s.index == 1 && std::abs(u[0] - 0.3) < 1e-9 ? 0.0 : 1.0;
    return {u[0], (0.0 * u[0]) / den + 1.0};  // 0 / 0 = NaN for that control
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage&) const {
    return {.next = {x[0] + p.u}, .cost = p.scale * p.u * p.u, .feasible = true};
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const None& w,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};
}  // namespace

TEST_CASE("a NaN from a split model's prepare says so", "[errors][session14]") {
  dpems::Problem<NanPrepareModel> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 601)),
                                    .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 11)),
                                    .exogenous = std::vector<None>(3)};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}),
                    Contains("stage 1, state (0), control (0.3)") && Contains("cost = nan") &&
                        Contains("not finite at the grid's corners and centre either (where it "
                                 "is feasible there): the state-independent part (prepare)"));
}

namespace {
// a NaN from the state-dependent part, above x = 0.7 only (a trial's NaN above 40 degC was
// blamed on prepare: the one other state tried was above 40 degC too)
struct NanAbove : NanPrepareModel {
  Prepared prepare(const dpems::Control<1>& u, const None&, const dpems::Stage&) const {
    return {u[0], 1.0};
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage&) const {
    const double c = x[0] > 0.7 ? std::numeric_limits<double>::quiet_NaN() : p.u * p.u;
    return {.next = {x[0] - p.u}, .cost = c, .feasible = true};
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const None& w,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};
}  // namespace

TEST_CASE("a NaN from the state-dependent part is not blamed on prepare", "[errors][session19]") {
  dpems::Problem<NanAbove> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 101)),
                             .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.1, 3)),
                             .exogenous = std::vector<None>(3)};
  CHECK_THROWS_WITH(
      dpems::solve(p, {0.5}),
      Contains("cost = nan") && Contains("it is finite at state (0)") &&
          Contains("it comes from the state-dependent part of the step, at states like (0.7)") &&
          !Contains("prepare"));
}

namespace {
// control 1 is the cheaper one and moves the state up by 0.3; control 0 stays, but is
// infeasible above 0.5: a path of control 1 breaks at stage 2 (0.9, where neither is
// admissible). A NaN price makes every arc of its stage infeasible.
struct EngineMustRun {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  struct Exogenous {
    double price = 1;
  };
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u,
                            const Exogenous& w, const dpems::Stage&) const {
    const bool run = u[0] > 0.5;
    return {.next = {x[0] + (run ? 0.3 : 0.0)},
            .cost = w.price * (run ? 1.0 : 2.0),
            .feasible = w.price >= 0 && (run || x[0] <= 0.5)};  // (NaN: false)
  }
};
}  // namespace

TEST_CASE("a best-effort path that breaks before a stage no path passes is said to say little",
          "[errors][session17]") {
  // a trial's path broke at stage 14 on one kernel and 50 on another for a NaN at stage 50:
  // before it every point is unreachable alike, and where the path breaks is arbitrary
  dpems::Problem<EngineMustRun> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                                  .controls = dpems::ControlGrid<1>(Axis::uniform(0, 1, 2)),
                                  .exogenous = std::vector<EngineMustRun::Exogenous>(30),
                                  .target = {.lo = {0.0}, .hi = {1.0}}};
  CHECK(dpems::solve(p, {0.0}).ok());  // control 0 all the way
  p.exogenous[20].price = kNaN;
  const auto s = dpems::solve(p, {0.0});
  INFO(s.message);
  CHECK(s.status == dpems::Status::target_unreachable);
  CHECK(s.lost_at_stage < 20);
  CHECK_THAT(s.message, Contains("breaks at stage " + std::to_string(s.lost_at_stage) +
                                 ", which says little: no path passes stage 20") &&
                            Contains("at stage 20 no grid point has any admissible control"));
}

// A trial's x0 of 2 values for 3 states compiled (std::array fills the rest with 0) and the
// error spoke only of a start outside the grid on state 2; with 0 inside the grid it would have
// solved from the wrong start.
TEST_CASE("a braced x0 with too few or too many values is refused", "[errors][session19]") {
  dpems::Problem<Integrator> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                               .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.5, 3)),
                               .exogenous = std::vector<None>(2)};
  CHECK(dpems::solve(p, {0.0}).ok());
  CHECK_THROWS_WITH(dpems::solve(p, {0.0, 0.5}),
                    Contains("x0: expected 1 value (one per state), got 2 values") &&
                        Contains("give the start of every state"));
  const auto b = dpems::backward(p);
  CHECK_THROWS_WITH(dpems::forward(p, b, {}), Contains("expected 1 value (one per state), got 0"));
  CHECK(dpems::forward(p, b, {0.5}).ok());
  const dpems::State<1> x0{0.0};
  CHECK(dpems::solve(p, x0).ok());  // a State still goes straight through
  CHECK_THROWS_WITH(dpems::simulate(p, {0.0, 1.0}, {{0.0}, {0.0}}),
                    Contains("x0: expected 1 value"));
}
