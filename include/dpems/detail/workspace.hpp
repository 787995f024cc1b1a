#pragma once
/// \file detail/workspace.hpp
/// What a backward pass allocates besides its result, and the one kernel choice.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "dpems/concepts.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/detail/kernels/avx2.hpp"
#include "dpems/detail/kernels/fused_avx512.hpp"
#include "dpems/detail/kernels/simd_common.hpp"
#include "dpems/detail/thread_pool.hpp"
#include "dpems/error.hpp"
#include "dpems/grid.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"
#include "dpems/solution.hpp"

namespace dpems::detail {

/// The first feasible arc of a stage with a non-finite result (task, control, point), for the
/// message; the smallest (task, control) wins, so the report does not depend on threads.
template <std::size_t N>
struct BadArc {
  std::size_t task = std::numeric_limits<std::size_t>::max(), c = 0, i = 0;
  StepResult<N> res{};
  bool before(const BadArc& o) const noexcept {
    return task < o.task || (task == o.task && c < o.c);
  }
};

/// Per-thread buffers of the backward pass: one segment's running minima, pass-1 results,
/// flags and point data.
template <std::size_t N, class PD, class P>
struct Scratch {
  static constexpr std::size_t L = segment_length;
  // running minima (see Minima): best cost strictly inside the level set, within the tolerance
  // band, the smallest level, and rule 3's control with its cost and level; argmins as control
  // indices held in doubles
  alignas(64) double bJ[L], bJt[L], bL[L], jL[L], bLt[L];
  alignas(64) double aJ[L], aJt[L], aL[L];
  // pass 1 output: next states (one row per state), stage costs, feasibility
  alignas(64) double nx[N][L];
  alignas(64) double cost[L];
  alignas(64) double feas[L], okv[L], nfv[L];
  // AVX-512 kernel: pass 1 results of a batch of controls (N next-state rows, costs,
  // feasibility, L apart each), the batch's control indices and prepared parts, and the
  // segment's axis-0 values padded to L
  alignas(64) double batch[control_batch][(N + 2) * L];
  double batch_controls[fused_batch];  // (either batch: fused_batch >= control_batch)
  alignas(64) double x0s[L];
  const P* batch_preps[fused_batch];
  alignas(64) double inb[L];  // 1.0 inside the stage's bounds (a double: see pass2)
  PointStore<PD, L> pd;
  std::size_t evals = 0, infeasible = 0;
  KernelPaths paths{};
  BadArc<N> bad{};
};

/// Segments (tasks) of the backward pass over a grid: rows of the contiguous axis, cut into
/// segment_length points.
template <std::size_t N>
std::size_t segments_of(const Grid<N>& g) noexcept {
  const std::size_t n0 = g.extent(0);
  return (g.size() / n0) * ((n0 + segment_length - 1) / segment_length);
}

/// Threads the backward pass asks for on a problem of this size, `tasks` segments a stage.
inline unsigned threads_for(const Options& opt, std::size_t points, std::size_t controls,
                            std::size_t tasks) {
  // an explicit request is honoured up to one thread a segment: more have nothing to do (a
  // trial's 5000 threads on 21 points took 1.9 s and 447 MB)
  if (opt.threads != 0)
    return static_cast<unsigned>(
        std::min<std::size_t>(opt.threads, std::max<std::size_t>(tasks, 1)));
  // Each stage costs one fork/join, which small stages do not repay: with all threads by
  // default, stages of fewer than 5*10^4 evaluations run on one (measured: study A at
  // 1001 x 21 gained at most 10 % from a second thread; docs/performance.md).
  if (points * controls < 50000) return 1;
  return hardware_threads();
}

/// Why no vector kernel can run this problem, whatever the CPU (nullptr: one can).
template <std::size_t N>
const char* simd_obstacle(const Grid<N>& g) {
  for (std::size_t d = 0; d < N; ++d)
    if (!g.axis(d).is_uniform() && AxisLookup::bytes_for(g.axis(d)) == 0)
      return "a non-uniform state axis whose range is more than 2^20 times its smallest spacing "
             "(the vector kernels' cell look-up would exceed 4 MiB; space the axis so that "
             "no spacing is below (hi - lo) / 2^20 for them)";
  if (g.size() >= (std::size_t{1} << 31)) return "a grid of 2^31 points or more";
  return nullptr;
}

/// Why the AVX-512 kernel cannot run this problem (nullptr: it can).
template <std::size_t N>
const char* avx512_obstacle(const Grid<N>& g) {
#if defined(DPEMS_HAVE_AVX512_PASS2)
  if (N > 4) return "more than four states";
  if (const char* why = simd_obstacle(g)) return why;
  if (!avx512_available()) return "a CPU without AVX-512 F and DQ";
  return nullptr;
#else
  (void)g;
  return "a build without the AVX-512 kernel (not x86-64 with GCC or clang, or DPEMS_NO_AVX512)";
#endif
}

/// Why the AVX2 kernel cannot run this problem (nullptr: it can).
template <std::size_t N>
const char* avx2_obstacle(const Grid<N>& g) {
#if defined(DPEMS_HAVE_AVX2_PASS2)
  if (N > 4) return "more than four states";
  if (const char* why = simd_obstacle(g)) return why;
  if (!avx2_available()) return "a CPU without AVX2 and FMA";
  return nullptr;
#else
  (void)g;
  return "a build without the AVX2 kernel (not x86-64 with GCC or clang, or DPEMS_NO_AVX2)";
#endif
}

/// Whether the vector kernels run model M in form `form` fused (the model inlined into the
/// kernel): point-split models, and steps that are templates over the number type.
template <class M>
constexpr bool fuses(ModelForm form) noexcept {
  if (form == ModelForm::point_split) return true;
  return form == ModelForm::split ? vector_step<M, ModelForm::split>()
                                  : vector_step<M, ModelForm::plain>();
}

/// The one kernel choice of a backward pass: it drives the dispatch and `Diagnostics::kernel`.
/// Automatic: AVX-512 where it can run, else AVX2, else the portable loops. `fused`: the
/// model's pass fuses into the vector kernels (fuses).
template <std::size_t N>
KernelUsed choose_kernel(const Grid<N>& g, const Options& opt, bool fused) {
  if (opt.kernel == Kernel::portable) return KernelUsed::portable;
  const auto refuse = [&](const char* what, const char* why) {
    fail_input("Options::kernel", std::string("a problem and CPU the ") + what + " kernel can run",
               std::string(why),
               "use Kernel::automatic (it takes the best kernel that can run, down to the "
               "portable loops)");
  };
  if (opt.kernel != Kernel::avx2) {
    const char* why = avx512_obstacle(g);
    if (!why) return fused ? KernelUsed::avx512_fused : KernelUsed::avx512;
    if (opt.kernel == Kernel::avx512) refuse("AVX-512", why);
  }
  const char* why = avx2_obstacle(g);
  if (!why) return fused ? KernelUsed::avx2_fused : KernelUsed::avx2;
  if (opt.kernel == Kernel::avx2) refuse("AVX2", why);
  return KernelUsed::portable;
}

}  // namespace dpems::detail
