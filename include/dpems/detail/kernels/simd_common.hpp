#pragma once
/// \file detail/kernels/simd_common.hpp
/// What the vector kernels (AVX2, AVX-512) share: their loop constants, the running minima they
/// update and what they count. No intrinsics here: the engine fills these on any build.

#include <cstddef>
#include <cstdint>

#include "dpems/concepts.hpp"
#include "dpems/detail/forms.hpp"
#if defined(__GNUC__) || defined(__clang__)
#include "dpems/simd.hpp"
#endif

/// The vector kernels' helpers (interpolation, updates, one block of pass 2) are always inlined
/// into their entry points: at -O2 (CMake's RelWithDebInfo) GCC 12 left `avx512_block` and
/// `avx512_interp` out of line (docs/performance.md, "-O2"); -O3 inlined them already. Not in
/// sanitizer builds (CI's ASan and TSan stages, -O2), which test correctness, not speed: there
/// the forced inlining made test_kernels.cpp compile in 845 s instead of 580 s.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define DPEMS_KERNEL_INLINE inline
#else
#define DPEMS_KERNEL_INLINE [[gnu::always_inline]] inline
#endif

namespace dpems::detail {

/// Controls per batch of the vector kernels (their running minima stay in registers over a
/// batch).
inline constexpr std::size_t control_batch = 8;

/// The clamps of a vector pass 2 (its `Clamp` template argument, a combination): onto the grid
/// before the bounds check (OutOfGrid::clamp), onto the boundary lines after it.
inline constexpr unsigned clamp_grid = 1, clamp_lines = 2;

/// Loop constants of a vector pass 2 (uniform axes).
template <std::size_t N>
struct SimdAxes {
  double lo[N], inv_step[N], max_cell[N];  ///< uniform cell look-up
  double clamp_lo[N], clamp_hi[N];         ///< -inf / +inf unless out-of-grid clamps
  double next_lo[N], next_hi[N];           ///< the next stage's bounds (with slack)
  double line_lo[N], line_hi[N];           ///< boundary lines: the clamp after the bounds check
  std::int64_t stride[N];                  ///< table entries between neighbours along each axis
  std::int64_t table_size = 0;             ///< points of the grid
};

/// Running minima of one segment (see the engine's Scratch): best cost strictly inside the
/// level set (bJ), within the tolerance (bJt), smallest level (bL, its cost jL); argmins as
/// control indices held in doubles.
struct SimdMinima {
  double *bJ, *aJ, *bJt, *aJt, *bL, *aL, *jL;
};

/// What one call of a vector pass 2 counted: blocks that took the window and the gather path
/// (for benchmarks and tests), points that reached the next grid, feasible points with a
/// non-finite result.
struct SimdPathCounts {
  std::size_t window = 0, gather = 0;
  std::size_t consecutive = 0;  ///< window blocks whose points lie in consecutive cells
  std::size_t reachable = 0, nonfinite = 0;
};

/// The first half of the fused kernels for a point-split model: the model for the B points of
/// a block (from t) and every control of a batch, into `out[b]` (N rows of next states, the
/// stage costs and the feasibility flags, B apart). Its `run` is always inlined into the
/// kernel, whose target attribute then compiles the model for that instruction set.
template <std::size_t N, class M, class D, class P>
struct PointSplitBlock {
  const M& m;
  const double* __restrict x0;  ///< the segment's axis-0 values (L of them)
  State<N> x;                   ///< the segment's other coordinates
  const PointStore<D, segment_length>& store;
  const P* const* __restrict preps;  ///< the batch's prepared parts
  Stage st;
  const double* __restrict inb;  ///< 1.0 inside the stage's bounds (L entries)

  template <std::size_t B>
  [[gnu::always_inline]] inline void run(std::size_t t, std::size_t nb,
                                         double (*__restrict out)[(N + 2) * B]) const {
    for (std::size_t b = 0; b < nb; ++b) {
      const P& prep = *preps[b];
      for (std::size_t i = 0; i < B; ++i) {
        State<N> xt = x;
        xt[0] = x0[t + i];
        const StepResult<N> res = step_at(m, xt, store, t + i, prep, st);
        for (std::size_t d = 0; d < N; ++d) out[b][d * B + i] = res.next[d];
        out[b][N * B + i] = res.cost;
        out[b][(N + 1) * B + i] = (res.feasible & (inb[t + i] != 0.0)) ? 1.0 : 0.0;
      }
    }
  }
};

#if defined(__GNUC__) || defined(__clang__)
/// Whether model M's step in form F is a vector step (`simd::vector_step`).
template <class M, ModelForm F>
constexpr bool vector_step() noexcept {
  return simd::vector_step<M, F>();
}

/// The first half of the fused kernels for a vector step (see vector_step): the model's step
/// in form F called once per control of the batch with B points of the block as
/// `simd::batch<B>` states, its results stored as PointSplitBlock's. Inlined into the kernel,
/// so the model's template is compiled for its instruction set.
template <std::size_t N, ModelForm F, class M>
struct VectorStepBlock {
  using Prep = PreparedT<M>;
  const M& m;
  const double* __restrict x0;           ///< the segment's axis-0 values (L of them)
  State<N> x;                            ///< the segment's other coordinates
  const Control<M::control_dim>* cvals;  ///< every control's values (plain)
  const Prep* prepared;                  ///< every control's prepared part (split)
  const double* __restrict controls;     ///< the batch's control indices
  const typename M::Exogenous* w;
  Stage st;
  const double* __restrict inb;  ///< 1.0 inside the stage's bounds (L entries)

  template <std::size_t B>
  [[gnu::always_inline]] inline void run(std::size_t t, std::size_t nb,
                                         double (*__restrict out)[(N + 2) * B]) const {
    using T = simd::batch<B>;
    simd::State<N, T> xs;
    xs[0] = T::load(x0 + t);
    for (std::size_t d = 1; d < N; ++d) xs[d] = T(x[d]);
    const simd::mask<B> in = T::load(inb + t) != 0.0;
    for (std::size_t b = 0; b < nb; ++b) {
      const auto c = static_cast<std::size_t>(controls[b]);
      simd::StepResult<N, B> res;
      if constexpr (F == ModelForm::split)
        res = m.step_prepared(xs, prepared[c], st);
      else
        res = m.step(xs, cvals[c], *w, st);
      for (std::size_t d = 0; d < N; ++d) res.next[d].store(out[b] + d * B);
      res.cost.store(out[b] + N * B);
      simd::select(res.feasible & in, T(1.0), T(0.0)).store(out[b] + (N + 1) * B);
    }
  }
};
#else
template <class M, ModelForm F>
constexpr bool vector_step() noexcept {
  return false;
}
#endif

}  // namespace dpems::detail
