// docs/tutorial-own-model.md: one vehicle written four times, from the plain form to the
// vector split form, solved with each; the four optima must be the same.
#include <cmath>
#include <cstdio>
#include <dpems/dpems.hpp>
#include <dpems/simd.hpp>
#include <string>
#include <vector>
namespace ds = dpems::simd;

// A range-extended city car: the wheels ask for power P_d (W, from a cycle, < 0 braking); an
// engine-generator gives P_e in [0, 20 kW] at fuel 1e-5 + 6.5e-8 P_e kg/s when on; the battery
// (V_oc = 300 + 60 SOC V, R = 0.15 ohm, 5 Ah) supplies the rest.
struct Car {
  double capacity_As = 5.0 * 3600, r_ohm = 0.15;
  template <class T>  // T = double, or a batch of grid points (form 4)
  DPEMS_SIMD_INLINE T voc(const T& soc) const {
    return 300.0 + 60.0 * soc;
  }
  double fuel_kg_s(double pe) const { return pe > 0 ? 1e-5 + 6.5e-8 * pe : 0.0; }
};

// 1. Plain: everything in step().
struct PlainCar {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = double;  // P_d (W)
  Car car;
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const double& pd,
                            const dpems::Stage& s) const {
    const double pb = pd - u[0], v = car.voc(x[0]);
    const double disc = v * v - 4 * car.r_ohm * pb;
    if (disc < 0) return {.feasible = false};
    const double i = (v - std::sqrt(disc)) * (0.5 / car.r_ohm);
    return {.next = {x[0] - i * (s.dt_s / car.capacity_As)},
            .cost = car.fuel_kg_s(u[0]) * s.dt_s,
            .feasible = true};
  }
};

// 2. Split: what does not depend on the state is computed once per (stage, control).
struct SplitCar {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = double;
  struct Prepared {
    bool feasible;  // false would veto the control for every state
    double pb_W, fuel_kg;
  };
  Car car;
  Prepared prepare(const dpems::Control<1>& u, const double& pd, const dpems::Stage& s) const {
    return {true, pd - u[0], car.fuel_kg_s(u[0]) * s.dt_s};
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    const double v = car.voc(x[0]);
    const double disc = v * v - 4 * car.r_ohm * p.pb_W;
    if (disc < 0) return {.feasible = false};
    const double i = (v - std::sqrt(disc)) * (0.5 / car.r_ohm);
    return {.next = {x[0] - i * (s.dt_s / car.capacity_As)}, .cost = p.fuel_kg, .feasible = true};
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const double& pd,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, pd, s), s);
  }
};

// 3. Point split: what depends only on the grid point (V_oc) is computed once per point; the
// per-arc remainder is branch-free arithmetic the engine's kernels vectorise.
struct FastCar {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = double;
  using Prepared = SplitCar::Prepared;
  struct PointData {
    double voc, voc2;
  };
  Car car;
  Prepared prepare(const dpems::Control<1>& u, const double& pd, const dpems::Stage& s) const {
    return {true, pd - u[0], car.fuel_kg_s(u[0]) * s.dt_s};
  }
  PointData point_data(const dpems::State<1>& x) const {  // no Stage: once per solve
    const double v = car.voc(x[0]);
    return {v, v * v};
  }
  dpems::StepResult<1> step_point(const dpems::State<1>& x, const PointData& d, const Prepared& p,
                                  const dpems::Stage& s) const {
    const double disc = d.voc2 - 4 * car.r_ohm * p.pb_W;
    const bool ok = disc >= 0;
    const double i = (d.voc - std::sqrt(ok ? disc : 0.0)) * (0.5 / car.r_ohm);
    dpems::StepResult<1> r;
    r.next[0] = x[0] - i * (s.dt_s / car.capacity_As);
    r.cost = p.fuel_kg;
    r.feasible = ok;
    return r;
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    return step_point(x, point_data(x), p, s);
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const double& pd,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, pd, s), s);
  }
};

// 4. Vector split: step_prepared written once over its number type T. With T = double it is
// the split form's step; the vector kernels run it with T = ds::batch<8> (AVX-512) or
// ds::batch<4> (AVX2), 8 or 4 grid points per call. No branch on the state: both sides are
// computed, and the feasibility is a mask.
struct VectorCar {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = double;
  using Prepared = SplitCar::Prepared;
  Car car;
  Prepared prepare(const dpems::Control<1>& u, const double& pd, const dpems::Stage& s) const {
    return {true, pd - u[0], car.fuel_kg_s(u[0]) * s.dt_s};
  }
  template <class T>
  DPEMS_SIMD_INLINE ds::Result<1, T> step_prepared(const ds::State<1, T>& x, const Prepared& p,
                                                   const dpems::Stage& s) const {
    const T v = car.voc(x[0]);
    const T disc = v * v - 4 * car.r_ohm * p.pb_W;
    const T i = (v - ds::sqrt(ds::max(disc, 0.0))) * (0.5 / car.r_ohm);
    return {.next = {x[0] - i * (s.dt_s / car.capacity_As)},
            .cost = T(p.fuel_kg),
            .feasible = disc >= 0.0};
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const double& pd,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, pd, s), s);
  }
};
// (a slip in the template's signature would run it one point at a time, silently)
static_assert(dpems::simd::vector_step<VectorCar>());

template <class M>
dpems::SolutionOf<M> run(const std::vector<double>& demand) {
  const dpems::Problem<M> p{.states = dpems::Grid<1>(dpems::Axis::uniform(0.3, 0.8, 101)),
                            .controls = dpems::ControlGrid<1>(dpems::Axis::uniform(0, 20e3, 41)),
                            .exogenous = demand,
                            .target = {.lo = {0.5}, .hi = {0.51}}};
  dpems::Options o;
  o.kernel = dpems::Kernel::portable;  // the same arithmetic in every form: bit-identical
  const auto s = dpems::solve(p, {0.5}, o);
  // (a vector step's form is split or plain: Diagnostics::model_lanes tells how many points a
  // call ran, 1 under Kernel::portable)
  const std::string form = std::string(dpems::to_string(s.diagnostics.model_form)) +
                           (dpems::simd::vector_step<M>() ? ", vector step" : "");
  std::printf("%-19s %s, fuel %.6f kg, final SOC %.4f\n", form.c_str(), dpems::to_string(s.status),
              s.total_cost, s.states.back()[0]);
  return s;
}

int main() {
  std::vector<double> demand;  // 10 minutes: cruise, accelerate, brake, stand
  for (int k = 0; k < 600; ++k)
    demand.push_back(k % 60 < 20 ? 8e3 : (k % 60 < 30 ? 25e3 : (k % 60 < 40 ? -12e3 : 0.0)));
  const auto a = run<PlainCar>(demand);
  const auto b = run<SplitCar>(demand);
  const auto c = run<FastCar>(demand);
  const auto d = run<VectorCar>(demand);
  const bool same = a.ok() && a.total_cost == b.total_cost && a.total_cost == c.total_cost &&
                    a.total_cost == d.total_cost && a.states == b.states && a.states == c.states &&
                    a.states == d.states;
  std::printf("same optimum in all four forms: %s\n", same ? "yes" : "no");
  return same ? 0 : 1;
}
