// The backward pass of the reference HEV: studies A and C over grid sizes, thread scaling, and
// the generic engine against hand-written loops. Counters: state-control evaluations per second
// (total and per thread) and the bytes of the stored control map.

#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "baseline.hpp"
#include "bench_common.hpp"
#include "bench_reference_vector.hpp"

namespace {

using dpems::hev::SocModel;
using dpems::hev::SocTempModel;
namespace sd = dpems::hev::detail;

// Rates count the evaluations the engine made (Diagnostics::evaluations: vetoed controls and
// points outside a stage's bounds excluded); `nominal_evals_per_s` counts points x controls x
// stages. The hand-written baselines evaluate every point and control (d.evaluations = 0).
void report(benchmark::State& state, const dpems::Diagnostics& d, std::size_t evals) {
  const double it = static_cast<double>(state.iterations());
  const double nominal = static_cast<double>(evals) * it;
  const double e = d.evaluations > 0 ? static_cast<double>(d.evaluations) * it : nominal;
  state.counters["evals_per_s"] = benchmark::Counter(e, benchmark::Counter::kIsRate);
  state.counters["evals_per_s_per_thread"] =
      benchmark::Counter(e / d.threads, benchmark::Counter::kIsRate);
  state.counters["ns_per_eval_thread"] =
      benchmark::Counter(e / d.threads, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["nominal_evals_per_s"] = benchmark::Counter(nominal, benchmark::Counter::kIsRate);
  state.counters["threads"] = d.threads;
  // share of the nominal points x controls x stages that the engine evaluated
  state.counters["evaluated_share"] = e / nominal;
  state.counters["control_map_bytes"] = static_cast<double>(d.control_map_bytes);
  state.counters["peak_bytes_estimate"] = static_cast<double>(d.memory.total());
  // AVX-512 kernel: share of 8-point blocks served by contiguous windows instead of gathers
  if (d.kernel_paths.window + d.kernel_paths.gather > 0) {
    const double blocks = static_cast<double>(d.kernel_paths.window + d.kernel_paths.gather);
    state.counters["window_share"] = static_cast<double>(d.kernel_paths.window) / blocks;
    state.counters["consecutive_share"] = static_cast<double>(d.kernel_paths.consecutive) / blocks;
  }
}

// Times backward() on p and reports the counters.
template <class M>
void time_backward(benchmark::State& state, const dpems::Problem<M>& p, const dpems::Options& o) {
  dpems::Diagnostics d;
  for (auto _ : state) {
    auto b = dpems::backward(p, o);
    d = b.diagnostics;
    benchmark::DoNotOptimize(b.cost0.data());
  }
  state.SetLabel(std::string(dpems::to_string(d.kernel)) + " " + dpems::to_string(d.model_form));
  report(state, d, p.states.size() * p.controls.size() * p.stages());
}

// The baseline must compute what the engine computes (penalty method): checked once after
// timing; then the counters of the baseline's run.
template <class M>
void check_baseline(benchmark::State& state, const dpems::Problem<M>& p,
                    const bench::BaselineResult& r) {
  dpems::Options o;
  o.final_state = dpems::FinalStateMethod::penalty;
  const auto b = dpems::backward(p, o);
  for (std::size_t q = 0; q < b.cost0.size(); ++q)
    if (std::abs(b.cost0[q] - r.cost0[q]) > 1e-9 * (1 + std::abs(b.cost0[q])))
      state.SkipWithError("hand-written and generic cost-to-go differ");
  dpems::Diagnostics d;
  d.threads = 1;
  report(state, d, p.states.size() * p.controls.size() * p.stages());
}

// The study A problem with range(0) SOC points and range(1) controls on the benchmark window.
dpems::Problem<SocModel<1>> study_a(const benchmark::State& state) {
  const auto st = bench::settings(static_cast<std::size_t>(state.range(0)), 2,
                                  static_cast<std::size_t>(state.range(1)));
  return sd::soc_problem(SocModel<1>{bench::hev()}, bench::cycle(), st, bench::hev());
}

// The study C problem with range(0) x range(1) states and range(2) controls.
dpems::Problem<SocTempModel<1>> study_c(const benchmark::State& state) {
  const auto st = bench::settings(static_cast<std::size_t>(state.range(0)),
                                  static_cast<std::size_t>(state.range(1)),
                                  static_cast<std::size_t>(state.range(2)));
  return sd::soc_temp_problem(SocTempModel<1>{bench::hev()}, bench::cycle(), st, bench::hev());
}

// Options of the generic-vs-hand-written comparison: penalty method, one thread; the kernel the
// CPU allows, or (portable != 0) the portable one, i.e. what a CPU without AVX-512 runs.
dpems::Options baseline_options(std::int64_t portable) {
  dpems::Options o;
  o.threads = 1;
  o.final_state = dpems::FinalStateMethod::penalty;
  o.kernel = portable ? dpems::Kernel::portable : dpems::Kernel::automatic;
  return o;
}

void BM_StudyA(benchmark::State& state) {
  dpems::Options o;
  o.threads = static_cast<unsigned>(state.range(2));
  time_backward(state, study_a(state), o);
}

void BM_StudyC(benchmark::State& state) {
  dpems::Options o;
  o.threads = static_cast<unsigned>(state.range(3));
  time_backward(state, study_c(state), o);
}

// The kernels on one problem, all threads: range(3) = 0 AVX-512, 1 AVX2, 2 portable (a kernel
// the CPU or build lacks is skipped). With the portable build (no -march) this is what CPUs
// with and without AVX-512 run.
dpems::Kernel kernel_arg(std::int64_t k) {
  return k == 0 ? dpems::Kernel::avx512 : (k == 1 ? dpems::Kernel::avx2 : dpems::Kernel::portable);
}

template <class M>
void time_kernel(benchmark::State& state, const dpems::Problem<M>& p, dpems::Options o,
                 std::int64_t k) {
  o.kernel = kernel_arg(k);
  try {  // the kernel choice as backward makes it: one that cannot run here is skipped
    (void)dpems::detail::choose_kernel(p.states, o,
                                       dpems::detail::fuses<M>(dpems::detail::form_for<M>(o)));
  } catch (const dpems::InvalidInput& e) {
    state.SkipWithError(e.what());
    return;
  }
  time_backward(state, p, o);
}

void BM_KernelA(benchmark::State& state) {
  dpems::Options o;
  o.final_state = dpems::FinalStateMethod::level_set;
  time_kernel(state, study_a(state), o, state.range(2));
}

// The final-state methods on study A, all threads, the automatic kernel: range(2) = 0 level
// set, 1 boundary line, 2 penalty.
void BM_MethodA(benchmark::State& state) {
  dpems::Options o;
  const std::int64_t m = state.range(2);
  o.final_state =
      m == 0 ? dpems::FinalStateMethod::level_set
             : (m == 1 ? dpems::FinalStateMethod::boundary_line : dpems::FinalStateMethod::penalty);
  time_backward(state, study_a(state), o);
}

void BM_KernelC(benchmark::State& state) {
  time_kernel(state, study_c(state), dpems::Options{}, state.range(3));
}

// The same problem on non-uniform axes of the same ranges and sizes (spacing varying 4:1
// along each axis): the kernels look the cells up (AxisLookup); range(3) the kernel.
void BM_KernelCN(benchmark::State& state) {
  auto p = study_c(state);
  std::array<dpems::Axis, 2> axes;
  for (std::size_t d = 0; d < 2; ++d) {
    const dpems::Axis& a = p.states.axis(d);
    std::vector<double> pts(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      const double u = static_cast<double>(i) / static_cast<double>(a.size() - 1);
      pts[i] = a.lo() + (a.hi() - a.lo()) *
                            (u + 0.6 * std::sin(2 * std::numbers::pi * u) / (2 * std::numbers::pi));
    }
    axes[d] = dpems::Axis::breakpoints(pts);
  }
  p.states = dpems::Grid<2>(axes);
  time_kernel(state, p, dpems::Options{}, state.range(3));
}

// The same problem with the reference model written as a vector step
// (bench_reference_vector.hpp); range(3) the kernel as BM_KernelC.
void BM_KernelCV(benchmark::State& state) {
  const auto st = bench::settings(static_cast<std::size_t>(state.range(0)),
                                  static_cast<std::size_t>(state.range(1)),
                                  static_cast<std::size_t>(state.range(2)));
  time_kernel(state,
              sd::soc_temp_problem(bench::ReferenceSocTempV<1>{bench::hev()}, bench::cycle(), st,
                                   bench::hev()),
              dpems::Options{}, state.range(3));
}

// Generic engine vs hand-written loops, same problem.
void BM_GenericA(benchmark::State& state) {
  time_backward(state, study_a(state), baseline_options(state.range(2)));
}

void BM_HandwrittenA(benchmark::State& state) {
  const auto cyc = bench::cycle();
  const int n = static_cast<int>(state.range(0)), nu = static_cast<int>(state.range(1));
  const auto& h = bench::hev();
  bench::BaselineResult r;
  for (auto _ : state) {
    r = bench::baseline_soc(h, cyc, n, nu, 0.4, 0.7, 0.4, 0.7, 1e10);
    benchmark::DoNotOptimize(r.cost0.data());
  }
  check_baseline(state, study_a(state), r);
}

void BM_GenericC(benchmark::State& state) {
  time_backward(state, study_c(state), baseline_options(state.range(3)));
}

void BM_HandwrittenC(benchmark::State& state) {
  const auto cyc = bench::cycle();
  const int n = static_cast<int>(state.range(0)), nt = static_cast<int>(state.range(1)),
            nu = static_cast<int>(state.range(2));
  const auto& h = bench::hev();
  bench::BaselineResult r;
  for (auto _ : state) {
    r = bench::baseline_soc_temp(h, cyc, n, nt, nu, 0.4, 0.7, 10, 30, 0.4, 0.7, 10, 30, 1e10);
    benchmark::DoNotOptimize(r.cost0.data());
  }
  check_baseline(state, study_c(state), r);
}

}  // namespace

// Study A: SOC points x controls, all threads.
BENCHMARK(BM_StudyA)
    ->ArgNames({"soc", "u", "threads"})
    ->ArgsProduct({{61, 201, 1001, 4001}, {21, 81}, {0}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// Study C: (SOC x temperature) x controls, all threads.
BENCHMARK(BM_StudyC)
    ->ArgNames({"soc", "temp", "u", "threads"})
    ->Args({61, 41, 21, 0})
    ->Args({61, 41, 81, 0})
    ->Args({201, 101, 21, 0})
    ->Args({201, 101, 81, 0})
    ->Args({801, 301, 21, 0})
    ->Args({801, 301, 81, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// Kernels: AVX-512, AVX2, portable on one problem (range "kernel": 0, 1, 2).
BENCHMARK(BM_KernelC)
    ->ArgNames({"soc", "temp", "u", "kernel"})
    ->ArgsProduct({{201}, {101}, {81}, {0, 1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_KernelCN)
    ->ArgNames({"soc", "temp", "u", "kernel"})
    ->ArgsProduct({{201}, {101}, {81}, {0, 1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_KernelCV)
    ->ArgNames({"soc", "temp", "u", "kernel"})
    ->ArgsProduct({{201}, {101}, {81}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_KernelA)
    ->ArgNames({"soc", "u", "kernel"})
    ->ArgsProduct({{4001}, {81}, {0, 1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_MethodA)
    ->ArgNames({"soc", "u", "method"})
    ->ArgsProduct({{1001, 4001}, {81}, {0, 1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// Thread scaling on the largest case.
BENCHMARK(BM_StudyC)
    ->Name("BM_ThreadScaling")
    ->ArgNames({"soc", "temp", "u", "threads"})
    ->Args({801, 301, 81, 1})
    ->Args({801, 301, 81, 2})
    ->Args({61, 41, 21, 1})
    ->Args({61, 41, 21, 2})
    ->Args({201, 21, 21, 1})
    ->Args({201, 21, 21, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// Abstraction cost: generic engine / hand-written loops (one thread, penalty method).
BENCHMARK(BM_GenericA)
    ->ArgNames({"soc", "u", "portable"})
    ->Args({1001, 81, 0})
    ->Args({1001, 81, 1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_HandwrittenA)->ArgNames({"soc", "u"})->Args({1001, 81})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_GenericC)
    ->ArgNames({"soc", "temp", "u", "portable"})
    ->Args({201, 101, 21, 0})
    ->Args({201, 101, 21, 1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_HandwrittenC)
    ->ArgNames({"soc", "temp", "u"})
    ->Args({201, 101, 21})
    ->Unit(benchmark::kMillisecond);
