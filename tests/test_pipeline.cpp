// The engine pipeline's failures and what it reports: an exception from any part of any model
// form on 1-4 threads, non-finite costs, the model form and kernel in the diagnostics, kernels
// that cannot run. What it computes (every pass, targets, rounding): test_pipeline_targets.cpp.

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>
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
/// Throws from the named part at stage 1 and x = 0.5.
enum class Part { step, prepare, step_prepared, point_data, step_point };
template <Part Where>
struct Thrower {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = None;
  struct Prepared {
    double u;
    std::size_t k;
  };
  struct PointData {
    double x;
  };
  static void maybe(Part here, double x, std::size_t k) {
    if (here == Where && k == 1 && std::abs(x - 0.5) < 1e-9) throw std::runtime_error("boom");
  }
  Prepared prepare(const dpems::Control<1>& u, const None&, const dpems::Stage& s) const {
    maybe(Part::prepare, 0.5, s.index);
    return {u[0], s.index};
  }
  PointData point_data(const dpems::State<1>& x, const dpems::Stage& s) const {
    maybe(Part::point_data, x[0], s.index);
    return {x[0]};
  }
  dpems::StepResult<1> step_point(const dpems::State<1>&, const PointData& d, const Prepared& p,
                                  const dpems::Stage& s) const {
    maybe(Part::step_point, d.x, s.index);
    return {{d.x + p.u}, p.u * p.u, true};
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    maybe(Part::step_prepared, x[0], s.index);
    return {{x[0] + p.u}, p.u * p.u, true};
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const None&,
                            const dpems::Stage& s) const {
    maybe(Part::step, x[0], s.index);
    return {{x[0] + u[0]}, u[0] * u[0], true};
  }
};

template <Part Where>
void throws_through(bool use_split) {
  const dpems::Problem<Thrower<Where>> p{
      .states = dpems::Grid<1>(Axis::uniform(0, 1, 1001)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.5, 6)),
      .exogenous = std::vector<None>(3),
      .target = {{0.9}, {1.0}}};
  for (unsigned threads = 1; threads <= 4; ++threads)
    for (const dpems::Kernel kern : {dpems::Kernel::automatic, dpems::Kernel::portable}) {
      INFO(threads << " thread(s), split " << use_split);
      const dpems::Options o{.threads = threads, .use_split = use_split, .kernel = kern};
      CHECK_THROWS_WITH(dpems::backward(p, o), "boom");
    }
}
}  // namespace

TEST_CASE("an exception from any part of any model form reaches the caller on 1-4 threads",
          "[pipeline][exceptions][threads]") {
  throws_through<Part::step>(false);       // plain
  throws_through<Part::prepare>(true);     // split forms: once per (stage, control)
  throws_through<Part::point_data>(true);  // point split, per point
  throws_through<Part::step_point>(true);  // point split, per arc (the fused kernel too)
  // the forward pass: an exception at the start state's stage 1
  const dpems::Problem<Thrower<Part::step_point>> p{
      .states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.5, 6)),
      .exogenous = std::vector<None>(1)};
  CHECK_NOTHROW(dpems::solve(p, {0.5}));  // stage 0 only
  const dpems::Problem<Thrower<Part::step>> q{
      .states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.0, 1)),
      .exogenous = std::vector<None>(2)};
  CHECK_THROWS_WITH(dpems::solve(q, {0.5}, {.use_split = false}), "boom");
}

TEST_CASE("a non-finite terminal cost off the grid and an overflowing total are errors",
          "[pipeline][errors]") {
  struct NanOffGrid : testmodels::Integrator {
    double terminal_cost(const dpems::State<1>& x) const {
      // finite on the grid points, NaN between them
      const double t = x[0] * 10;
      return std::abs(t - std::round(t)) < 1e-9 ? 0.0 : std::numeric_limits<double>::quiet_NaN();
    }
  };
  const dpems::Problem<NanOffGrid> p{.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                                     .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.25, 2)),
                                     .exogenous = std::vector<None>(1),
                                     .target = {{0.2}, {0.3}}};
  CHECK_THROWS_WITH(dpems::solve(p, {0.0}, {.forward = ForwardMode::value}),
                    Catch::Contains("terminal_cost at the final state (0.25)") &&
                        Catch::Contains("expected a finite terminal cost, got nan"));
  struct Huge : testmodels::Integrator {
    dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const None&,
                              const dpems::Stage&) const {
      return {{x[0] + u[0]}, -1e308, true};
    }
  };
  const dpems::Problem<Huge> q{.states = dpems::Grid<1>(Axis::uniform(0, 1, 11)),
                               .controls = dpems::ControlGrid<1>(Axis::uniform(0, 0.1, 2)),
                               .exogenous = std::vector<None>(3)};
  CHECK_THROWS_WITH(dpems::solve(q, {0.0}), Catch::Contains("expected a finite sum"));
}

TEST_CASE("Diagnostics name the model form and the kernel, an impossible kernel is refused",
          "[pipeline][kernel]") {
  const auto p = storage_problem<VetoStorage<true>>();
  const auto a = dpems::backward(p, {.kernel = dpems::Kernel::portable});
  CHECK(a.diagnostics.kernel == dpems::KernelUsed::portable);
  CHECK(a.diagnostics.model_form == dpems::ModelForm::point_split);
  const auto b = dpems::backward(p, {.use_split = false});
  CHECK(b.diagnostics.model_form == dpems::ModelForm::plain);
  // the vector kernels look up the cells of a non-uniform axis, unless its range is more than
  // 2^20 times its smallest spacing (the look-up's table): asked for, each is refused with the
  // reason, and the automatic choice runs the portable loops
  auto n = p;
  n.states = dpems::Grid<1>(Axis::breakpoints({0, 1e-7, 0.3, 0.6, 0.7, 1.0}));
  for (const dpems::Kernel k : {dpems::Kernel::avx512, dpems::Kernel::avx2}) {
#if defined(DPEMS_HAVE_AVX512_PASS2) && defined(DPEMS_HAVE_AVX2_PASS2)
    CHECK_THROWS_WITH(dpems::backward(n, {.kernel = k}), Catch::Contains("Options::kernel") &&
                                                             Catch::Contains("non-uniform") &&
                                                             Catch::Contains("smallest spacing"));
#else  // not x86-64 (AArch64, ...): the vector kernels are not built, and say so
    CHECK_THROWS_WITH(dpems::backward(n, {.kernel = k}),
                      Catch::Contains("Options::kernel") && Catch::Contains("a build without the"));
#endif
  }
  CHECK(dpems::backward(n, {}).diagnostics.kernel == dpems::KernelUsed::portable);
#if defined(DPEMS_HAVE_AVX512_PASS2) && defined(DPEMS_HAVE_AVX2_PASS2)
  auto m = p;
  m.states = dpems::Grid<1>(Axis::breakpoints({0, 0.1, 0.3, 0.6, 0.7, 1.0}));
  if (dpems::detail::avx2_available())
    CHECK(dpems::backward(m, {.kernel = dpems::Kernel::avx2}).diagnostics.kernel ==
          dpems::KernelUsed::avx2_fused);
  if (dpems::detail::avx512_available()) {
    CHECK(dpems::backward(m, {}).diagnostics.kernel == dpems::KernelUsed::avx512_fused);
    const auto c = dpems::backward(p, {.kernel = dpems::Kernel::avx512});
    CHECK(c.diagnostics.kernel == dpems::KernelUsed::avx512_fused);
    // the boundary line runs on the vector kernels too
    const auto d = dpems::backward(p, {.final_state = FinalStateMethod::boundary_line});
    CHECK(d.diagnostics.kernel == dpems::KernelUsed::avx512_fused);
  }
  if (dpems::detail::avx2_available()) {
    const auto e = dpems::backward(p, {.kernel = dpems::Kernel::avx2});
    CHECK(e.diagnostics.kernel == dpems::KernelUsed::avx2_fused);
    const auto f = dpems::backward(p, {.use_split = false, .kernel = dpems::Kernel::avx2});
    CHECK(f.diagnostics.kernel == dpems::KernelUsed::avx2);
  }
#endif
}
