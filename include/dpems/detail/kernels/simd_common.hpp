#pragma once
/// \file detail/kernels/simd_common.hpp
/// What the vector kernels (AVX2, AVX-512) share: their loop constants, the running minima they
/// update and what they count. No intrinsics here: the engine fills these on any build.

#include <cstddef>
#include <cstdint>

#include "dpems/concepts.hpp"
#include "dpems/detail/forms.hpp"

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

/// The first half of the fused kernels: a point-split model for the B points of a block (from
/// t) and every control of a batch, into `out[b]` (N rows of next states, the stage costs and
/// the feasibility flags, B apart). Always inlined into the kernel, whose target attribute then
/// compiles the model for that instruction set.
template <std::size_t N, std::size_t B, class M, class D, class P>
[[gnu::always_inline]] inline void model_block(const M& m, const double* __restrict x0,
                                               const State<N>& x,
                                               const PointStore<D, segment_length>& store,
                                               const P* const* __restrict preps, std::size_t nb,
                                               const Stage& st, std::size_t t,
                                               const double* __restrict inb,
                                               double (*__restrict out)[(N + 2) * B]) {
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

}  // namespace dpems::detail
