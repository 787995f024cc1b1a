// Benchmarks of user-style models (issue 12, part 1): the series hybrid (SOC; SOC x battery
// temperature), a range extender with a 2-D (on/off x power) control grid, and a three-state
// series hybrid (SOC, battery and coolant temperature), each in the model forms the docs describe
// (plain, split, point-split, and the vector steps: plain and split as templates over the number
// type) and beside a hand-written dense DP loop of the same model.
//
// All cases: JN-1015 from stage 500 on (DPEMS_BENCH_STAGES stages, default 100; bench_common.hpp),
// 1 s stages, penalty method with infeasible_cost = 2 kg (more than any path's fuel: at most
// 4.6 g per stage) and one thread, so that the hand-written loop (one thread, the same penalty,
// the same grid) is the like-for-like baseline. The models and physics are in bench_models.hpp.
//
// Counters (as bench_backward.cpp): evals_per_s (Diagnostics::evaluations: vetoed controls not
// counted), evals_per_s_per_thread, ns_per_eval_thread, nominal_evals_per_s (points x controls x
// stages) and evaluated_share; the label names the kernel and the model form that ran
// (Diagnostics::kernel / model_form). The hand-written cases count nominal evaluations (they
// evaluate every point and control but skip vetoed controls before any work) and check, once after
// timing, that the engine's optimal cost-to-go at x0 equals theirs to 1e-9 (1 + |J|) (the kernels
// agree to rounding, docs/performance.md); a mismatch, or an x0 that cannot reach the target (the
// check would be vacuous), fails the benchmark.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "bench_common.hpp"
#include "bench_models.hpp"

namespace {

using namespace bench::models;

constexpr double kInfeasibleCost = 2.0;  // kg; the penalty of unreachable points (MyInf)
constexpr double kTol = 1e-9;            // engine vs hand-written: |dJ| <= kTol * (1 + |J|)

/// A uniform axis and the target along it, shared by the engine's problem and the hand loops.
struct Ax {
  double lo, hi;
  std::size_t n;
  double target_lo, target_hi;
  double step() const { return (hi - lo) / static_cast<double>(n - 1); }
  double at(std::size_t i) const { return lo + step() * static_cast<double>(i); }
  dpems::Axis axis() const { return dpems::Axis::uniform(lo, hi, n); }
  // inside the target with the engine's tolerance (1e-3 of a cell, docs/theory.md "Targets")
  bool in_target(double x) const {
    const double tol = 1e-3 * step();
    return x >= target_lo - tol && x <= target_hi + tol;
  }
  // inside the grid, widened by 1e-12 of its span as the engine's admission rule does
  bool in_grid(double x) const {
    const double e = 1e-12 * (hi - lo);
    return x >= lo - e && x <= hi + e;
  }
  // cell j and weight w of x, clamped onto the grid
  void locate(double x, std::size_t& j, double& w) const {
    const double t = std::clamp((x - lo) / step(), 0.0, static_cast<double>(n - 1));
    j = std::min(static_cast<std::size_t>(t), n - 2);
    w = t - static_cast<double>(j);
  }
};

// Grids, targets and start states (x0 on a grid point, inside the target).
// Charge-sustaining targets SOC_N >= SOC_0 (with SOC_N >= 0.5 a 100 s window runs on the battery
// alone, at zero fuel).
// 1: series hybrid, SOC 0.3..0.8 (801 points), P_g 0..60 kW (81), SOC_N in [0.55, 0.6], x0 0.55.
constexpr Ax kSoc1{0.3, 0.8, 801, 0.55, 0.6};
constexpr std::size_t kSoc1X0 = 400;
// 2: SOC 201 points x battery temperature 0..60 degC (61), theta_N <= 40 degC, x0 (0.55, 25).
constexpr Ax kSoc2{0.3, 0.8, 201, 0.55, 0.6};
constexpr Ax kTemp2{0.0, 60.0, 61, 0.0, 40.0};
constexpr std::size_t kSoc2X0 = 100, kTemp2X0 = 25;
constexpr Ax kPg{0.0, 60e3, 81, 0, 0};
// 3: range extender, SOC 0.1..0.9 (1001 points), SOC_N in [0.34, 0.9], x0 0.34; engine on/off
// (discrete) x P_g 0..30 kW (31).
constexpr Ax kSoc3{0.1, 0.9, 1001, 0.34, 0.9};
constexpr std::size_t kSoc3X0 = 300;
constexpr Ax kOn{0.0, 1.0, 2, 0, 0};
constexpr Ax kPg3{0.0, 30e3, 31, 0, 0};
// 4: SOC 61 x battery temperature 0..60 degC (21) x coolant 20..100 degC (11), P_g 41 values;
// SOC_N in [0.55, 0.6], theta_N <= 45 degC, coolant free; x0 (0.55, 24 degC, 20 degC: cold start).
constexpr Ax kSoc4{0.3, 0.8, 61, 0.55, 0.6};
constexpr Ax kTemp4{0.0, 60.0, 21, 0.0, 45.0};
constexpr Ax kCool4{20.0, 100.0, 11, 20.0, 100.0};
constexpr std::size_t kSoc4X0 = 30, kTemp4X0 = 8, kCool4X0 = 0;
constexpr Ax kPg4{0.0, 60e3, 41, 0, 0};
constexpr double kDt = 1.0;  // s, the Problem's default dt_s

std::vector<Drive> drives() {
  std::vector<Drive> d;
  for (const auto& s : bench::cycle().stages) d.push_back({s.speed_mps, s.accel_mps2});
  return d;
}

// kernel: 0 automatic, 1 portable, 2 AVX2 (forced: on an AVX-512 machine, what a CPU without
// AVX-512 runs)
dpems::Options options(long kernel) {
  dpems::Options o;
  o.final_state = dpems::FinalStateMethod::penalty;
  o.infeasible_cost = kInfeasibleCost;
  o.threads = 1;
  o.kernel = kernel == 1   ? dpems::Kernel::portable
             : kernel == 2 ? dpems::Kernel::avx2
                           : dpems::Kernel::automatic;
  return o;
}

// ---------------------------------------------------------------------------------------------
// Problems, for any form of the model (the model type is deduced from the argument)

template <class Mod>
dpems::Problem<Mod> series_soc_problem(const Mod& m) {
  return {.model = m,
          .states = dpems::Grid<1>(kSoc1.axis()),
          .controls = dpems::ControlGrid<1>(kPg.axis()),
          .exogenous = drives(),
          .target = {.lo = {kSoc1.target_lo}, .hi = {kSoc1.target_hi}}};
}

template <class Mod>
dpems::Problem<Mod> series_soc_temp_problem(const Mod& m) {
  return {.model = m,
          .states = dpems::Grid<2>(kSoc2.axis(), kTemp2.axis()),
          .controls = dpems::ControlGrid<1>(kPg.axis()),
          .exogenous = drives(),
          .target = {.lo = {kSoc2.target_lo, kTemp2.target_lo},
                     .hi = {kSoc2.target_hi, kTemp2.target_hi}}};
}

template <class Mod>
dpems::Problem<Mod> range_extender_problem(const Mod& m) {
  dpems::ControlGrid<2> u(kOn.axis(), kPg3.axis());
  u.set_discrete(0);  // on/off is index-valued (docs/options.md, "Problem fields")
  return {.model = m,
          .states = dpems::Grid<1>(kSoc3.axis()),
          .controls = u,
          .exogenous = drives(),
          .target = {.lo = {kSoc3.target_lo}, .hi = {kSoc3.target_hi}}};
}

template <class Mod>
dpems::Problem<Mod> three_state_problem(const Mod& m) {
  return {.model = m,
          .states = dpems::Grid<3>(kSoc4.axis(), kTemp4.axis(), kCool4.axis()),
          .controls = dpems::ControlGrid<1>(kPg4.axis()),
          .exogenous = drives(),
          .target = {.lo = {kSoc4.target_lo, kTemp4.target_lo, kCool4.target_lo},
                     .hi = {kSoc4.target_hi, kTemp4.target_hi, kCool4.target_hi}}};
}

// ---------------------------------------------------------------------------------------------
// Hand-written dense DP loops: what a user writes in ten minutes. Backward over the stages, the
// per-(stage, control) powertrain once per stage, the per-point battery once per solve, then per
// point the controls with the battery arc and a (bi-, tri-)linear interpolation of the next
// cost-to-go. Penalty method: kInfeasibleCost outside the target at K and at points without an
// admissible control; the cost-to-go is clipped at it. Axis 0 is contiguous (like cost0).

// SOC models (1 and 3): `prep(k, pr)` fills the prepared arcs of stage k.
template <class Prep>
std::vector<double> hand_soc(const Battery& bat, const Ax& ax, std::size_t n_u, std::size_t K,
                             Prep&& prep) {
  const std::size_t n = ax.n;
  const double dsoc = kDt / bat.capacity_As;
  std::vector<double> J(n), Jn(n);
  std::vector<Cell> cell(n);
  for (std::size_t i = 0; i < n; ++i) {
    J[i] = ax.in_target(ax.at(i)) ? 0.0 : kInfeasibleCost;
    cell[i] = cell_at(bat, ax.at(i), 25.0);
  }
  std::vector<BusPrep> pr(n_u);
  for (std::size_t k = K; k-- > 0;) {
    prep(k, pr);
    for (std::size_t i = 0; i < n; ++i) {
      const double x = ax.at(i);
      double best = kInfeasibleCost;
      for (std::size_t c = 0; c < n_u; ++c) {
        if (!pr[c].feasible) continue;
        const Arc a = battery_arc(cell[i], pr[c].pb_W, bat);
        if (!a.ok) continue;
        const double xn = x - a.is * dsoc;
        if (!ax.in_grid(xn)) continue;
        std::size_t j;
        double w;
        ax.locate(xn, j, w);
        best = std::min(best, pr[c].fuel_kg + (1 - w) * J[j] + w * J[j + 1]);
      }
      Jn[i] = best;
    }
    J.swap(Jn);
  }
  return J;
}

std::vector<double> hand_series_soc(const SeriesSoc& m, const std::vector<Drive>& w) {
  return hand_soc(m.bat, kSoc1, kPg.n, w.size(), [&](std::size_t k, std::vector<BusPrep>& pr) {
    const MotorDemand md = m.drive.motor(w[k]);
    for (std::size_t c = 0; c < kPg.n; ++c) {
      const double pg = kPg.at(c);
      pr[c] = {md.feasible, md.p_el_W + m.aux_W - pg, m.gen.fuel_kg_s(pg) * kDt};
    }
  });
}

std::vector<double> hand_range_extender(const RangeExtender& m, const std::vector<Drive>& w) {
  const std::size_t n_u = kOn.n * kPg3.n;
  return hand_soc(m.bat, kSoc3, n_u, w.size(), [&](std::size_t k, std::vector<BusPrep>& pr) {
    const MotorDemand md = m.drive.motor(w[k]);
    for (std::size_t g = 0; g < kPg3.n; ++g) {
      const double pg = kPg3.at(g);
      pr[g] = {md.feasible && g == 0, md.p_el_W + m.aux_off_W - pg, 0.0};  // off
      pr[kPg3.n + g] = {md.feasible, md.p_el_W + m.aux_on_W - pg,
                        m.gen.running_kg_s(pg) * kDt};  // on
    }
  });
}

std::vector<double> hand_series_soc_temp(const SeriesSocTemp& m, const std::vector<Drive>& w) {
  const Ax &as = kSoc2, &at = kTemp2;
  const std::size_t n0 = as.n, n1 = at.n, P = n0 * n1, n_u = kPg.n;
  const double dsoc = kDt / m.bat.capacity_As, dtemp = kDt / m.bat.heat_capacity_J_K;
  std::vector<double> J(P), Jn(P);
  std::vector<Cell> cell(P);
  for (std::size_t b = 0; b < n1; ++b)
    for (std::size_t i = 0; i < n0; ++i) {
      const std::size_t q = i + n0 * b;
      J[q] = as.in_target(as.at(i)) && at.in_target(at.at(b)) ? 0.0 : kInfeasibleCost;
      cell[q] = cell_at(m.bat, as.at(i), at.at(b));
    }
  std::vector<BusPrep> pr(n_u);
  for (std::size_t k = w.size(); k-- > 0;) {
    const MotorDemand md = m.drive.motor(w[k]);
    for (std::size_t c = 0; c < n_u; ++c) {
      const double pg = kPg.at(c);
      pr[c] = {md.feasible, md.p_el_W + m.aux_W - pg, m.gen.fuel_kg_s(pg) * kDt};
    }
    for (std::size_t b = 0; b < n1; ++b) {
      const double th = at.at(b);
      for (std::size_t i = 0; i < n0; ++i) {
        const double soc = as.at(i);
        const Cell& ce = cell[i + n0 * b];
        double best = kInfeasibleCost;
        for (std::size_t c = 0; c < n_u; ++c) {
          if (!pr[c].feasible) continue;
          const Arc a = battery_arc(ce, pr[c].pb_W, m.bat);
          if (!a.ok) continue;
          const double sn = soc - a.is * dsoc;
          const double tn = th + dtemp * (ce.r * a.i * a.i - ce.cool_W);
          if (!as.in_grid(sn) || !at.in_grid(tn)) continue;
          std::size_t j, l;
          double wa, wb;
          as.locate(sn, j, wa);
          at.locate(tn, l, wb);
          const double* r0 = &J[j + n0 * l];
          const double* r1 = r0 + n0;
          const double v =
              (1 - wb) * ((1 - wa) * r0[0] + wa * r0[1]) + wb * ((1 - wa) * r1[0] + wa * r1[1]);
          best = std::min(best, pr[c].fuel_kg + v);
        }
        Jn[i + n0 * b] = best;
      }
    }
    J.swap(Jn);
  }
  return J;
}

std::vector<double> hand_three_state(const SeriesThreeState& m, const std::vector<Drive>& w) {
  const Ax &as = kSoc4, &at = kTemp4, &ae = kCool4;
  const std::size_t n0 = as.n, n1 = at.n, n2 = ae.n, n01 = n0 * n1, P = n01 * n2, n_u = kPg4.n;
  const double dsoc = kDt / m.bat.capacity_As, dtemp = kDt / m.bat.heat_capacity_J_K;
  const double dcool = kDt / m.coolant.heat_capacity_J_K;
  std::vector<double> J(P), Jn(P);
  std::vector<Cell> cell(P);
  std::vector<double> cold(n2), loss(n2);
  for (std::size_t e = 0; e < n2; ++e) {
    cold[e] = m.coolant.cold_factor(ae.at(e));
    loss[e] = m.coolant.loss_W(ae.at(e));
    for (std::size_t b = 0; b < n1; ++b)
      for (std::size_t i = 0; i < n0; ++i) {
        const std::size_t q = i + n0 * b + n01 * e;
        J[q] = as.in_target(as.at(i)) && at.in_target(at.at(b)) && ae.in_target(ae.at(e))
                   ? 0.0
                   : kInfeasibleCost;
        cell[q] = cell_at(m.bat, as.at(i), at.at(b));
      }
  }
  struct Prep {
    bool feasible;
    double pb, fuel, heat_fuel, heat_pg;
  };
  std::vector<Prep> pr(n_u);
  for (std::size_t k = w.size(); k-- > 0;) {
    const MotorDemand md = m.drive.motor(w[k]);
    for (std::size_t c = 0; c < n_u; ++c) {
      const double pg = kPg4.at(c), mf = m.gen.fuel_kg_s(pg);
      pr[c] = {md.feasible, md.p_el_W + m.aux_W - pg, mf * kDt,
               m.coolant.to_coolant * m.coolant.lhv_J_kg * mf, m.coolant.to_coolant * pg};
    }
    for (std::size_t e = 0; e < n2; ++e) {
      const double te = ae.at(e);
      for (std::size_t b = 0; b < n1; ++b) {
        const double th = at.at(b);
        for (std::size_t i = 0; i < n0; ++i) {
          const double soc = as.at(i);
          const std::size_t q = i + n0 * b + n01 * e;
          const Cell& ce = cell[q];
          double best = kInfeasibleCost;
          for (std::size_t c = 0; c < n_u; ++c) {
            const Prep& p = pr[c];
            if (!p.feasible) continue;
            const Arc a = battery_arc(ce, p.pb, m.bat);
            if (!a.ok) continue;
            const double sn = soc - a.is * dsoc;
            const double tn = th + dtemp * (ce.r * a.i * a.i - ce.cool_W);
            const double en = te + dcool * (cold[e] * p.heat_fuel - p.heat_pg - loss[e]);
            if (!as.in_grid(sn) || !at.in_grid(tn) || !ae.in_grid(en)) continue;
            std::size_t j, l, f;
            double wa, wb, wc;
            as.locate(sn, j, wa);
            at.locate(tn, l, wb);
            ae.locate(en, f, wc);
            const double* c00 = &J[j + n0 * l + n01 * f];
            const double* c10 = c00 + n0;
            const double* c01 = c00 + n01;
            const double* c11 = c01 + n0;
            const double v0 = (1 - wb) * ((1 - wa) * c00[0] + wa * c00[1]) +
                              wb * ((1 - wa) * c10[0] + wa * c10[1]);
            const double v1 = (1 - wb) * ((1 - wa) * c01[0] + wa * c01[1]) +
                              wb * ((1 - wa) * c11[0] + wa * c11[1]);
            best = std::min(best, p.fuel * cold[e] + (1 - wc) * v0 + wc * v1);
          }
          Jn[q] = best;
        }
      }
    }
    J.swap(Jn);
  }
  return J;
}

// ---------------------------------------------------------------------------------------------
// The hand-written loops of the plain and split forms: the loop a user writes in ten minutes
// around the model's own functions when the model is written in that form. Plain: `step` for
// every (stage, point, control); split: `prepare` once per (stage, control) (a vetoed control
// skipped), then `step_prepared` per arc. The same penalty, target and grid rules as the loops
// above, an N-linear interpolation over the 2^N corners of the cell. They compute what the
// model's form asks for and no more (nothing hoisted that the form does not hoist): the
// like-for-like baseline of the engine running that form.
template <class M, bool Split>
struct PrepOf {
  using type = char;  // plain: nothing prepared
};
template <class M>
struct PrepOf<M, true> {
  using type = typename M::Prepared;
};

template <bool Split, std::size_t N, class M>
std::vector<double> hand_form(const M& m, const dpems::Problem<M>& p, const std::array<Ax, N>& ax) {
  const std::size_t K = p.exogenous.size(), n_u = p.controls.size();
  std::array<std::size_t, N> stride{};
  std::size_t P = 1;
  for (std::size_t d = 0; d < N; ++d) {
    stride[d] = P;
    P *= ax[d].n;
  }
  std::vector<double> J(P), Jn(P);
  std::vector<dpems::State<N>> xs(P);
  for (std::size_t q = 0; q < P; ++q) {
    bool in = true;
    for (std::size_t d = 0; d < N; ++d) {
      xs[q][d] = ax[d].at((q / stride[d]) % ax[d].n);
      in = in && ax[d].in_target(xs[q][d]);
    }
    J[q] = in ? 0.0 : kInfeasibleCost;
  }
  std::vector<dpems::Control<M::control_dim>> us(n_u);
  for (std::size_t c = 0; c < n_u; ++c) us[c] = p.controls.control(c);
  using Prep = typename PrepOf<M, Split>::type;
  std::vector<Prep> prep(n_u);
  for (std::size_t k = K; k-- > 0;) {
    const dpems::Stage st{k, K, kDt};
    if constexpr (Split)
      for (std::size_t c = 0; c < n_u; ++c) prep[c] = m.prepare(us[c], p.exogenous[k], st);
    for (std::size_t q = 0; q < P; ++q) {
      double best = kInfeasibleCost;
      for (std::size_t c = 0; c < n_u; ++c) {
        dpems::StepResult<N> r;
        if constexpr (Split) {
          if (!prep[c].feasible) continue;
          r = m.step_prepared(xs[q], prep[c], st);
        } else {
          r = m.step(xs[q], us[c], p.exogenous[k], st);
        }
        if (!r.feasible) continue;
        bool in = true;
        for (std::size_t d = 0; d < N; ++d) in = in && ax[d].in_grid(r.next[d]);
        if (!in) continue;
        std::array<std::size_t, N> j;
        std::array<double, N> wt;
        std::size_t base = 0;
        for (std::size_t d = 0; d < N; ++d) {
          ax[d].locate(r.next[d], j[d], wt[d]);
          base += j[d] * stride[d];
        }
        double v = 0;
        for (std::size_t corner = 0; corner < (std::size_t{1} << N); ++corner) {
          double f = 1;
          std::size_t off = base;
          for (std::size_t d = 0; d < N; ++d) {
            const bool up = (corner >> d) & 1U;
            f *= up ? wt[d] : 1 - wt[d];
            off += up ? stride[d] : 0;
          }
          v += f * J[off];
        }
        best = std::min(best, r.cost + v);
      }
      Jn[q] = best;
    }
    J.swap(Jn);
  }
  return J;
}

// ---------------------------------------------------------------------------------------------
// Timing and counters

void report(benchmark::State& state, const dpems::Diagnostics& d, std::size_t nominal_per_it,
            unsigned threads) {
  const double it = static_cast<double>(state.iterations());
  const double nominal = static_cast<double>(nominal_per_it) * it;
  const double e = d.evaluations > 0 ? static_cast<double>(d.evaluations) * it : nominal;
  const double th = threads > 0 ? threads : 1;
  state.counters["evals_per_s"] = benchmark::Counter(e, benchmark::Counter::kIsRate);
  state.counters["evals_per_s_per_thread"] =
      benchmark::Counter(e / th, benchmark::Counter::kIsRate);
  state.counters["ns_per_eval_thread"] =
      benchmark::Counter(e / th, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["nominal_evals_per_s"] = benchmark::Counter(nominal, benchmark::Counter::kIsRate);
  state.counters["evaluated_share"] = e / nominal;
  state.counters["threads"] = th;
}

template <class M>
std::size_t nominal(const dpems::Problem<M>& p) {
  return p.states.size() * p.controls.size() * p.stages();
}

// The engine's backward pass on p: time, counters, label "<kernel> <form>".
template <class M>
void engine_case(benchmark::State& state, const dpems::Problem<M>& p, long kernel) {
  const dpems::Options o = options(kernel);
  dpems::Diagnostics d;
  for (auto _ : state) {
    auto b = dpems::backward(p, o);
    d = b.diagnostics;
    benchmark::DoNotOptimize(b.cost0.data());
  }
  report(state, d, nominal(p), d.threads);
  state.SetLabel(std::string(dpems::to_string(d.kernel)) + " " +
                 std::string(dpems::to_string(d.model_form)) +
                 (d.model_lanes > 1 ? " x" + std::to_string(d.model_lanes) : std::string()));
}

// range(0) selects the form: 0 plain, 1 split, 2 point-split (model M), 3 plain and 4 split
// vector steps (model MV, the same physics as a template over the number type); range(1): the
// kernel (options()).
template <class M, class MV, class MakeProblem>
void engine_by_form(benchmark::State& state, MakeProblem make) {
  const long kernel = state.range(1);
  switch (state.range(0)) {
    case 0:
      engine_case(state, make(Plain<M>{}), kernel);
      break;
    case 1:
      engine_case(state, make(Split<M>{}), kernel);
      break;
    case 3:
      engine_case(state, make(Plain<MV>{}), kernel);
      break;
    case 4:
      engine_case(state, make(MV{}), kernel);
      break;
    default:
      engine_case(state, make(M{}), kernel);
      break;
  }
}

// The hand-written loop `hand()` (returns the stage-0 cost-to-go, axis 0 fastest): time, then
// the check against the engine (point-split form, automatic kernel) at grid point q0 = x0.
template <class M, class Hand>
void hand_case(benchmark::State& state, const dpems::Problem<M>& p, std::size_t q0, Hand hand) {
  std::vector<double> J;
  for (auto _ : state) {
    J = hand();
    benchmark::DoNotOptimize(J.data());
  }
  const auto b = dpems::backward(p, options(0));
  const double je = b.cost0[q0], jh = J[q0];
  double max_diff = 0;
  for (std::size_t q = 0; q < J.size(); ++q)
    max_diff = std::max(max_diff, std::abs(b.cost0[q] - J[q]));
  state.counters["cost_x0"] = jh;
  state.counters["cost_x0_engine"] = je;
  state.counters["max_abs_diff_table"] = max_diff;
  dpems::Diagnostics none;  // evaluations = 0: the nominal count
  report(state, none, nominal(p), 1);
  state.SetLabel("hand-written loop");
  if (!(std::abs(je - jh) <= kTol * (1 + std::abs(je))))
    state.SkipWithError("hand-written and engine cost-to-go at x0 differ");
  else if (!(jh < kInfeasibleCost))
    state.SkipWithError("x0 cannot reach the target: the comparison would be vacuous");
}

// ---------------------------------------------------------------------------------------------
// The cases

void BM_SeriesSoc(benchmark::State& state) {
  engine_by_form<SeriesSoc, SeriesSocV>(state, [](const auto& m) { return series_soc_problem(m); });
}
void BM_SeriesSocHand(benchmark::State& state) {
  const auto p = series_soc_problem(SeriesSoc{});
  hand_case(state, p, kSoc1X0, [&] { return hand_series_soc(p.model, p.exogenous); });
}

void BM_SeriesSocTemp(benchmark::State& state) {
  engine_by_form<SeriesSocTemp, SeriesSocTempV>(
      state, [](const auto& m) { return series_soc_temp_problem(m); });
}
void BM_SeriesSocTempHand(benchmark::State& state) {
  const auto p = series_soc_temp_problem(SeriesSocTemp{});
  hand_case(state, p, kSoc2X0 + kSoc2.n * kTemp2X0,
            [&] { return hand_series_soc_temp(p.model, p.exogenous); });
}

void BM_RangeExtender(benchmark::State& state) {
  engine_by_form<RangeExtender, RangeExtenderV>(
      state, [](const auto& m) { return range_extender_problem(m); });
}
void BM_RangeExtenderHand(benchmark::State& state) {
  const auto p = range_extender_problem(RangeExtender{});
  hand_case(state, p, kSoc3X0, [&] { return hand_range_extender(p.model, p.exogenous); });
}

void BM_ThreeState(benchmark::State& state) {
  engine_by_form<SeriesThreeState, ThreeStateV>(
      state, [](const auto& m) { return three_state_problem(m); });
}
void BM_ThreeStateHand(benchmark::State& state) {
  const auto p = three_state_problem(SeriesThreeState{});
  hand_case(state, p, kSoc4X0 + kSoc4.n * (kTemp4X0 + kTemp4.n * kCool4X0),
            [&] { return hand_three_state(p.model, p.exogenous); });
}

// The hand-written loops of the plain (range(0) = 0) and split (1) forms, checked as the
// others: hand_form around the case's model written in that form.
template <class M, std::size_t N, class MakeProblem>
void hand_by_form(benchmark::State& state, MakeProblem make, std::size_t q0,
                  const std::array<Ax, N>& ax) {
  if (state.range(0) == 0) {
    const auto p = make(Plain<M>{});
    hand_case(state, p, q0, [&] { return hand_form<false, N>(p.model, p, ax); });
  } else {
    const auto p = make(Split<M>{});
    hand_case(state, p, q0, [&] { return hand_form<true, N>(p.model, p, ax); });
  }
  state.SetLabel(state.range(0) == 0 ? "hand-written loop, plain step"
                                     : "hand-written loop, split step");
}
void BM_SeriesSocHandForm(benchmark::State& state) {
  hand_by_form<SeriesSoc, 1>(state, [](const auto& m) { return series_soc_problem(m); }, kSoc1X0,
                             {kSoc1});
}
void BM_SeriesSocTempHandForm(benchmark::State& state) {
  hand_by_form<SeriesSocTemp, 2>(state, [](const auto& m) { return series_soc_temp_problem(m); },
                                 kSoc2X0 + kSoc2.n * kTemp2X0, {kSoc2, kTemp2});
}
void BM_RangeExtenderHandForm(benchmark::State& state) {
  hand_by_form<RangeExtender, 1>(state, [](const auto& m) { return range_extender_problem(m); },
                                 kSoc3X0, {kSoc3});
}
void BM_ThreeStateHandForm(benchmark::State& state) {
  hand_by_form<SeriesThreeState, 3>(state, [](const auto& m) { return three_state_problem(m); },
                                    kSoc4X0 + kSoc4.n * (kTemp4X0 + kTemp4.n * kCool4X0),
                                    {kSoc4, kTemp4, kCool4});
}

// form: 0 plain, 1 split, 2 point-split, 3 vector plain, 4 vector split; kernel: 0 automatic,
// 1 portable, 2 AVX2 (options()). Real time for
// the rates (as bench_backward.cpp); the CPU column is the process's (every thread), which on a
// shared machine is the steadier figure of a one-thread run.
void forms(benchmark::internal::Benchmark* b) {
  b->ArgNames({"form", "kernel"})
      ->Args({0, 0})
      ->Args({0, 1})
      ->Args({1, 0})
      ->Args({1, 1})
      ->Args({2, 0})
      ->Args({2, 1})
      ->Args({3, 0})
      ->Args({4, 0})
      ->Args({4, 1})
      ->Args({2, 2})
      ->Args({4, 2})
      ->Unit(benchmark::kMillisecond)
      ->MeasureProcessCPUTime()
      ->UseRealTime();
}

}  // namespace

// 1. Series hybrid, SOC (801) x P_g (81).
BENCHMARK(BM_SeriesSoc)->Apply(forms);
BENCHMARK(BM_SeriesSocHand)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();
// The hand-written loops of the plain and split forms (range "form": 0, 1), each case.
void hand_forms(benchmark::internal::Benchmark* b) {
  b->ArgNames({"form"})
      ->Arg(0)
      ->Arg(1)
      ->Unit(benchmark::kMillisecond)
      ->MeasureProcessCPUTime()
      ->UseRealTime();
}
BENCHMARK(BM_SeriesSocHandForm)->Apply(hand_forms);
// 2. Series hybrid, SOC x battery temperature (201 x 61) x P_g (81).
BENCHMARK(BM_SeriesSocTemp)->Apply(forms);
BENCHMARK(BM_SeriesSocTempHand)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime();
BENCHMARK(BM_SeriesSocTempHandForm)->Apply(hand_forms);
// 3. Range extender, SOC (1001) x (on/off x P_g) (2 x 31).
BENCHMARK(BM_RangeExtender)->Apply(forms);
BENCHMARK(BM_RangeExtenderHand)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime();
BENCHMARK(BM_RangeExtenderHandForm)->Apply(hand_forms);
// 4. Three states, SOC x battery temperature x coolant (61 x 21 x 11) x P_g (41).
BENCHMARK(BM_ThreeState)->Apply(forms);
BENCHMARK(BM_ThreeStateHand)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();
BENCHMARK(BM_ThreeStateHandForm)->Apply(hand_forms);
