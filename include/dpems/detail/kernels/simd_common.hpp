#pragma once
/// \file detail/kernels/simd_common.hpp
/// What the vector kernels (AVX2, AVX-512) share: their loop constants, the running minima they
/// update and what they count. No intrinsics here: the engine fills these on any build.

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "dpems/concepts.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/grid.hpp"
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

/// Controls per batch of the unfused vector kernels (their running minima stay in registers
/// over a batch): pass 1 writes a batch's results for a whole segment, (N + 2) rows of
/// `segment_length` per control, which for 8 controls stay in the first-level cache.
inline constexpr std::size_t control_batch = 8;

/// Controls per batch of the fused kernels: the model's results are those of one block of
/// points (a few kB for 32 controls), and a larger batch loads and stores the running minima
/// less often. 32 against 8 ran the AVX-512 / AVX2 kernels of study C (BM_KernelC
/// 201 x 101 x 81) about 4 % / 4.5 % faster, vector steps 8-18 % (docs/performance-log.md,
/// "Session 26").
inline constexpr std::size_t fused_batch = 32;
static_assert(fused_batch >= control_batch, "the workspace's batch arrays hold either batch");

/// The clamps of a vector pass 2 (its `Clamp` template argument, a combination): onto the grid
/// before the bounds check (OutOfGrid::clamp), onto the boundary lines after it.
inline constexpr unsigned clamp_grid = 1, clamp_lines = 2;

/// The vector kernels' cell look-up on a non-uniform axis: a uniform table of bins over
/// [lo, hi] whose entry b counts the interior breakpoints in bins below b (`bin_cell`). The
/// bins are at most the smallest spacing wide, and narrower where rounding would put two
/// interior breakpoints into one bin (checked with the kernels' own arithmetic when the table
/// is made), so a bin holds at most one: the cell of
/// x in bin b is `bin_cell[b]`, or one more when x reaches the next breakpoint. A load and a
/// compare per lane instead of a binary search; then the weight as the portable pass computes
/// it, (x - p[i]) / (p[i + 1] - p[i]): exactly the portable pass's cell and weight. Both tables
/// end in `pad` copies of their last entry, so that a kernel reads whole vectors from any
/// entry.
struct AxisLookup {
  /// Most bins of one axis (4 MiB of table): an axis whose range is more than 2^20 times its
  /// smallest spacing runs the portable kernel.
  static constexpr std::size_t max_bins = std::size_t{1} << 20;
  /// Entries after the last of each table.
  static constexpr std::size_t pad = 32;

  std::vector<double> points;          ///< the breakpoints, padded (empty: no look-up)
  std::vector<std::int32_t> bin_cell;  ///< per bin: interior breakpoints in the bins below
  double lo = 0, hi = 0;               ///< the axis's range
  double bin_inv = 0;                  ///< bins per unit of the axis
  double bin_max = 0;                  ///< the last bin

  /// Whether this axis has a look-up (is non-uniform and not too unevenly spaced).
  bool active() const noexcept { return !points.empty(); }

  /// The bin of x in [lo, hi] as the kernels compute it (x - lo, times bin_inv, at most
  /// bin_max, truncated).
  std::int64_t bin(double x) const noexcept {
    return static_cast<std::int64_t>(std::min((x - lo) * bin_inv, bin_max));
  }

  /// The bins of axis a's look-up (0: none, a uniform axis or one whose spacing varies too
  /// much); sets lo, hi, bin_inv and bin_max to them.
  std::size_t bins_for(const Axis& a) {
    const std::size_t n = a.size();
    if (a.is_uniform() || n < 3 || n > (std::size_t{1} << 30)) return 0;
    const std::vector<double>& p = a.points();
    double smallest = p[1] - p[0];
    for (std::size_t i = 2; i < n; ++i) smallest = std::min(smallest, p[i] - p[i - 1]);
    lo = p.front();
    hi = p.back();
    const double wanted = (hi - lo) / smallest;  // bins of the smallest spacing
    for (double bins = std::max(wanted, static_cast<double>(n));
         bins <= static_cast<double>(max_bins); bins *= 2) {
      const auto nb = static_cast<std::size_t>(bins) + 1;
      bin_inv = static_cast<double>(nb) / (hi - lo);
      bin_max = static_cast<double>(nb - 1);
      // at most one interior breakpoint per bin, in the kernels' arithmetic (rounding can put
      // two into one bin where bins are as wide as the smallest spacing: then twice as many)
      bool one_each = true;
      for (std::size_t i = 2; i + 1 < n && one_each; ++i) one_each = bin(p[i]) > bin(p[i - 1]);
      if (one_each) return nb;
    }
    return 0;
  }

  /// The bytes of axis a's look-up (0 for none).
  static std::size_t bytes_for(const Axis& a) {
    AxisLookup t;
    const std::size_t nb = t.bins_for(a);
    return nb == 0 ? 0 : (nb + pad) * sizeof(std::int32_t) + (a.size() + pad) * sizeof(double);
  }

  /// The look-up of a non-uniform axis; inactive for a uniform one, or when its spacing
  /// varies too much (more than max_bins bins).
  static AxisLookup of(const Axis& a) {
    AxisLookup t;
    const std::size_t nb = t.bins_for(a);
    if (nb == 0) return t;
    const std::vector<double>& p = a.points();
    const std::size_t n = p.size();
    t.bin_cell.assign(nb + pad, 0);
    std::size_t i = 1;  // the next interior breakpoint
    for (std::size_t b = 0; b < nb + pad; ++b) {
      while (i + 1 < n && t.bin(p[i]) < static_cast<std::int64_t>(b)) ++i;
      t.bin_cell[b] = static_cast<std::int32_t>(i - 1);
    }
    t.points = p;
    t.points.resize(n + pad, p.back());
    return t;
  }
};

/// Loop constants of a vector pass 2.
template <std::size_t N>
struct SimdAxes {
  double lo[N], inv_step[N], max_cell[N];  ///< uniform cell look-up
  double hi[N];                            ///< the axes' upper ends
  const double* points[N];                 ///< non-uniform axes: breakpoints (else nullptr)
  const std::int32_t* bin_cell[N];         ///< non-uniform axes: AxisLookup::bin_cell
  double bin_inv[N], bin_max[N];           ///< non-uniform axes: AxisLookup's
  double clamp_lo[N], clamp_hi[N];         ///< -inf / +inf unless out-of-grid clamps
  double next_lo[N], next_hi[N];           ///< the next stage's bounds (with slack)
  double line_lo[N], line_hi[N];           ///< boundary lines: the clamp after the bounds check
  std::int64_t stride[N];                  ///< table entries between neighbours along each axis
  std::int64_t table_size = 0;             ///< points of the grid
};

/// The look-ups of a grid's non-uniform axes (AxisLookup::of per axis).
template <std::size_t N>
std::array<AxisLookup, N> axis_lookups(const Grid<N>& g) {
  std::array<AxisLookup, N> t;
  for (std::size_t d = 0; d < N; ++d) t[d] = AxisLookup::of(g.axis(d));
  return t;
}

/// The loop constants of grid g for the vector kernels, the non-uniform axes looked up in
/// `lookups` (which must outlive them); the grid clamps when `clamp` (OutOfGrid::clamp), no
/// next-stage bounds and no boundary lines yet (the caller's, per stage).
template <std::size_t N>
SimdAxes<N> simd_axes_of(const Grid<N>& g, bool clamp, const std::array<AxisLookup, N>& lookups) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  SimdAxes<N> a{};
  for (std::size_t d = 0; d < N; ++d) {
    const Axis& ax = g.axis(d);
    a.lo[d] = ax.lo();
    a.hi[d] = ax.hi();
    a.inv_step[d] = ax.inv_step();
    a.max_cell[d] = static_cast<double>(ax.size() - 2);
    a.points[d] = lookups[d].active() ? lookups[d].points.data() : nullptr;
    a.bin_cell[d] = lookups[d].bin_cell.data();
    a.bin_inv[d] = lookups[d].bin_inv;
    a.bin_max[d] = lookups[d].bin_max;
    a.clamp_lo[d] = clamp ? ax.lo() : -inf;
    a.clamp_hi[d] = clamp ? ax.hi() : inf;
    a.next_lo[d] = -inf;
    a.next_hi[d] = inf;
    a.line_lo[d] = -inf;
    a.line_hi[d] = inf;
    a.stride[d] = static_cast<std::int64_t>(g.stride(d));
  }
  a.table_size = static_cast<std::int64_t>(g.size());
  return a;
}

/// The differences along axis 0 of a table of `size` points in rows of `n0` (axis 0
/// contiguous): d[q] = t[q + 1] - t[q], and 0 at a row's last point, which is never a cell's
/// lower corner. The consecutive paths of the vector kernels read them instead of each corner's
/// upper neighbour: the same subtraction as theirs (so the same interpolated value) made once
/// per stage instead of once per control.
inline void axis0_differences(const double* __restrict t, double* __restrict d, std::size_t n0,
                              std::size_t size) noexcept {
  for (std::size_t q0 = 0; q0 < size; q0 += n0) {
    for (std::size_t i = 0; i + 1 < n0; ++i) d[q0 + i] = t[q0 + i + 1] - t[q0 + i];
    d[q0 + n0 - 1] = 0.0;
  }
}

/// Running minima of one segment (see the engine's Scratch): best cost strictly inside the
/// level set (bJ), within the tolerance (bJt), smallest level (bL, its cost jL); argmins as
/// control indices held in doubles.
struct SimdMinima {
  double *bJ, *aJ, *bJt, *aJt, *bL, *aL, *jL, *bLt;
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

/// Points per model call of the fused AVX2 kernel: 8 for a point-split model (its loop, two
/// vectors of 4, shares the per-control set-up), 4 for a vector step (`simd::batch<4>`, as
/// docs/concepts.md says and `Diagnostics::model_lanes` reports).
template <class Block>
inline constexpr std::size_t avx2_model_points = 8;
template <std::size_t N, ModelForm F, class M>
inline constexpr std::size_t avx2_model_points<VectorStepBlock<N, F, M>> = 4;
#else
template <class M, ModelForm F>
constexpr bool vector_step() noexcept {
  return false;
}
#endif

}  // namespace dpems::detail
