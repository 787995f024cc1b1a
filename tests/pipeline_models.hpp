#pragma once
// The models that test_pipeline.cpp and test_pipeline_targets.cpp share (one engine pipeline
// test split in two translation units: each model form instantiates the whole engine).

#include <vector>

#include <dpems/dpems.hpp>

#include "models.hpp"

namespace pipelinemodels {

using testmodels::None;

/// A storage x+ = x + 0.0731 u (next states off the grid), cost (1 - u)^2: the cheapest control
/// is u = 1. Controls u > 0.5 are vetoed by the prepared part. `Repeat`: step_point repeats the
/// veto (returns infeasible); otherwise it relies on the engine honouring the veto, as
/// docs/concepts.md allows.
template <bool Repeat>
struct VetoStorage {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = None;
  struct Prepared {
    bool feasible;
    double du, cost;
  };
  struct PointData {
    double x;
  };
  Prepared prepare(const dpems::Control<1>& u, const None&, const dpems::Stage&) const {
    return {u[0] <= 0.5, 0.0731 * u[0], (1.0 - u[0]) * (1.0 - u[0])};
  }
  PointData point_data(const dpems::State<1>& x) const { return {x[0]}; }
  dpems::StepResult<1> step_point(const dpems::State<1>&, const PointData& d, const Prepared& p,
                                  const dpems::Stage&) const {
    return {{d.x + p.du}, p.cost, Repeat ? p.feasible : true};
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    return step_point(x, point_data(x), p, s);
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const None& w,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};

template <class M>
dpems::Problem<M> storage_problem() {
  return {.states = dpems::Grid<1>(dpems::Axis::uniform(0, 1, 41)),
          .controls = dpems::ControlGrid<1>(dpems::Axis::uniform(-1, 1, 21)),
          .exogenous = std::vector<None>(8),
          .target = {{0.6}, {0.7}}};
}

}  // namespace pipelinemodels
