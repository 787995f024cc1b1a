#pragma once
/// \file detail/kernels/avx2.hpp
/// Pass 2 of the backward kernel written with AVX2 and FMA intrinsics, four points at a time,
/// for one to four states: bounds check, multilinear interpolation of the next cost-to-go (and
/// level set), running minima. Uniform axes compute their cells; non-uniform ones look them up
/// (AxisLookup). The kernel of CPUs without AVX-512 (Zen 2/3, most
/// laptops), and of three and four states everywhere.
///
/// When the four points' corners lie at four consecutive offsets of the table (neighbouring
/// points move to neighbouring cells, the common case on physical dynamics) they are read with
/// two unaligned loads per table row; when they lie within 6 entries above the first one's, with
/// two loads and permutes; otherwise they are gathered (AMD's gathers are slow). All paths use
/// the same arithmetic (the blend of the AVX-512 kernel), so the result does not depend on the
/// path.
///
/// Built on x86-64 with GCC or clang unless `DPEMS_NO_AVX2` is defined. When the translation
/// unit targets AVX2 and FMA it is ordinary code; otherwise its functions carry
/// `target("avx2,fma")` and the engine calls them only when the CPU reports both
/// (`avx2_available()`, checked once): a default build takes this path on any AVX2 machine.

#if !defined(DPEMS_NO_AVX2) && defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define DPEMS_HAVE_AVX2_PASS2 1
#if defined(__AVX2__) && defined(__FMA__)
#define DPEMS_AVX2_TARGET
#else
#define DPEMS_AVX2_TARGET [[gnu::target("avx2,fma")]]
#endif

#include <immintrin.h>

#include <cstddef>
#include <cstdint>
#include <limits>

#include "dpems/concepts.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/detail/kernels/simd_common.hpp"

namespace dpems::detail {

/// True when the CPU executes AVX2 and FMA (always, when the compiler targets them).
inline bool avx2_available() noexcept {
#if defined(__AVX2__) && defined(__FMA__)
  return true;
#else
  static const bool ok = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return ok;
#endif
}

/// Rows of axis 0 that a point's corners span: one per corner of axes 1..N-1.
template <std::size_t N>
inline constexpr std::size_t avx2_rows = std::size_t{1} << (N - 1);

/// The loop constants of `SimdAxes` as vectors, made once per call.
template <std::size_t N>
struct Avx2Consts {
  __m256d lo[N], inv_step[N], max_cell[N], cell_hi[N], clamp_lo[N], clamp_hi[N];
  __m256d next_lo[N], next_hi[N], line_lo[N], line_hi[N];
  __m256d hi[N], bin_inv[N], bin_max[N];  ///< non-uniform axes (avx2_lookup)
  __m128i last_cell[N];                   ///< non-uniform axes: the last cell
  __m128i stride[N];                      ///< 32-bit strides (tables of < 2^31 points)
  __m256d stride_pd[N];                   ///< the same as doubles (exact)
  __m128i row_offset[avx2_rows<N>];       ///< table offset of each corner row (bit d-1: axis d)
  std::int64_t row_start[avx2_rows<N>];   ///< the same as scalars
  std::int64_t span = 0;                  ///< the largest row offset
  /// The last window start whose loads stay inside the table: consecutive, window paths.
  std::int64_t consecutive_end = 0, window_end = 0;
  DPEMS_AVX2_TARGET explicit Avx2Consts(const SimdAxes<N>& ax) noexcept {
    for (std::size_t d = 0; d < N; ++d) {
      lo[d] = _mm256_set1_pd(ax.lo[d]);
      hi[d] = _mm256_set1_pd(ax.hi[d]);
      bin_inv[d] = _mm256_set1_pd(ax.bin_inv[d]);
      bin_max[d] = _mm256_set1_pd(ax.bin_max[d]);
      // (only a looked-up axis has one: max_cell of a one-point axis is out of int range)
      last_cell[d] = _mm_set1_epi32(ax.points[d] ? static_cast<int>(ax.max_cell[d]) : 0);
      inv_step[d] = _mm256_set1_pd(ax.inv_step[d]);
      max_cell[d] = _mm256_set1_pd(ax.max_cell[d]);
      cell_hi[d] = _mm256_set1_pd(ax.max_cell[d] + 1.0);
      clamp_lo[d] = _mm256_set1_pd(ax.clamp_lo[d]);
      clamp_hi[d] = _mm256_set1_pd(ax.clamp_hi[d]);
      next_lo[d] = _mm256_set1_pd(ax.next_lo[d]);
      next_hi[d] = _mm256_set1_pd(ax.next_hi[d]);
      line_lo[d] = _mm256_set1_pd(ax.line_lo[d]);
      line_hi[d] = _mm256_set1_pd(ax.line_hi[d]);
      stride[d] = _mm_set1_epi32(static_cast<int>(ax.stride[d]));
      stride_pd[d] = _mm256_set1_pd(static_cast<double>(ax.stride[d]));
    }
    for (std::size_t r = 0; r < avx2_rows<N>; ++r) {
      std::int64_t off = 0;
      for (std::size_t d = 1; d < N; ++d)
        if ((r >> (d - 1)) & 1U) off += ax.stride[d];
      row_start[r] = off;
      row_offset[r] = _mm_set1_epi32(static_cast<int>(off));
      span = off > span ? off : span;
    }
    consecutive_end = ax.table_size - span - 5;
    window_end = ax.table_size - span - 8;
  }
};

/// Running minima of one block of 4 points, held in registers while a batch of controls runs;
/// `rule3`: the lanes that have no control within the tolerance yet (see Minima), all bits set.
struct Avx2Block {
  __m256d bJ, aJ, bJt, aJt, bL, aL, jL, bLt, rule3;
};

/// The running minima of the block at point t.
template <bool Level>
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE Avx2Block avx2_load_block(const SimdMinima& mins,
                                                                std::size_t t) noexcept {
  Avx2Block m{};
  m.bJ = _mm256_load_pd(mins.bJ + t);
  m.aJ = _mm256_load_pd(mins.aJ + t);
  if constexpr (Level) {
    m.bJt = _mm256_load_pd(mins.bJt + t);
    m.aJt = _mm256_load_pd(mins.aJt + t);
    m.bL = _mm256_load_pd(mins.bL + t);
    m.aL = _mm256_load_pd(mins.aL + t);
    m.jL = _mm256_load_pd(mins.jL + t);
    m.bLt = _mm256_load_pd(mins.bLt + t);
    m.rule3 = _mm256_cmp_pd(m.aJt, _mm256_setzero_pd(), _CMP_LT_OQ);
  }
  return m;
}

/// Stores the running minima of the block at point t.
template <bool Level>
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE void avx2_store_block(const SimdMinima& mins, std::size_t t,
                                                            const Avx2Block& m) noexcept {
  _mm256_store_pd(mins.bJ + t, m.bJ);
  _mm256_store_pd(mins.aJ + t, m.aJ);
  if constexpr (Level) {
    _mm256_store_pd(mins.bJt + t, m.bJt);
    _mm256_store_pd(mins.aJt + t, m.aJt);
    _mm256_store_pd(mins.bL + t, m.bL);
    _mm256_store_pd(mins.aL + t, m.aL);
    _mm256_store_pd(mins.jL + t, m.jL);
    _mm256_store_pd(mins.bLt + t, m.bLt);
  }
}

/// The lanes of the block at point t of a segment of `len` points (all bits set: live).
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE __m256d avx2_live(std::size_t len, std::size_t t) noexcept {
  const double rem = static_cast<double>(len - t);
  return _mm256_cmp_pd(_mm256_set_pd(3, 2, 1, 0), _mm256_set1_pd(rem), _CMP_LT_OQ);
}

/// The lanes where x is not finite (NaN or +-inf): there, and only there, x - x is NaN.
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE __m256d avx2_nonfinite(__m256d x) noexcept {
  const __m256d d = _mm256_sub_pd(x, x);
  return _mm256_cmp_pd(d, d, _CMP_UNORD_Q);
}

/// `m ? b : a` per lane, for masks whose lanes are all ones or all zeros. GCC 12 compiles
/// `_mm256_blendv_pd` with a mask that is not a compare's own result (an AND of two) as a
/// compare of the mask with zero and then the blend: one more instruction and a zeroed register
/// per blend, three per control in pass 2. The instruction itself there; elsewhere the intrinsic.
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE __m256d avx2_blend(__m256d a, __m256d b, __m256d m) noexcept {
#if defined(__GNUC__) && !defined(__clang__)
  __m256d r;
  __asm__("vblendvpd {%3, %2, %1, %0|%0, %1, %2, %3}" : "=x"(r) : "x"(a), "x"(b), "x"(m));
  return r;
#else
  return _mm256_blendv_pd(a, b, m);
#endif
}

/// Takes `val` (and control `cv` as argmin) where it is strictly below `best` in the lanes of
/// `take`; returns those lanes.
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE __m256d avx2_update(__m256d& best, __m256d& arg, __m256d take,
                                                          __m256d val, __m256d cv) noexcept {
  const __m256d better = _mm256_and_pd(take, _mm256_cmp_pd(val, best, _CMP_LT_OQ));
  best = avx2_blend(best, val, better);
  arg = avx2_blend(arg, cv, better);
  return better;
}

/// The level set's update of the running minima `m` by one control (value j, level l, index
/// cv) in the lanes `ok`: rules 1 and 2 where a lane is within the tolerance, the plain minimum
/// of the level, and rule 3 in the lanes that have no control within the tolerance yet.
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE void avx2_level_update(Avx2Block& m, __m256d ok, __m256d l,
                                                             __m256d j, __m256d cv,
                                                             __m256d tol) noexcept {
  const __m256d zero = _mm256_setzero_pd();
  // the level +inf where a point does not reach the grid: then every test below fails there
  // (+inf - bL is +inf, or NaN where bL is +inf), and none needs the mask `ok` again
  l = avx2_blend(_mm256_set1_pd(std::numeric_limits<double>::infinity()), l, ok);
  const __m256d r3 = m.rule3;  // (before this control)
  // rules 1 and 2 only where a lane is within the tolerance (tol >= 0: inside the level set
  // is within it too), which no lane of an unreachable block ever is
  const __m256d in_tol = _mm256_cmp_pd(l, tol, _CMP_LE_OQ);
  if (_mm256_movemask_pd(in_tol) != 0) {
    avx2_update(m.bJ, m.aJ, _mm256_cmp_pd(l, zero, _CMP_LE_OQ), j, cv);  // (within it: tol >= 0)
    const __m256d got = avx2_update(m.bJt, m.aJt, in_tol, j, cv);
    m.rule3 = _mm256_andnot_pd(got, r3);
  }
  m.bL = _mm256_min_pd(l, m.bL);  // (as std::min(bL, l))
  // rule 3 where no control is within the tolerance yet: a smaller level, or a tie (within
  // level_tie) at a lower cost, as the portable pass; skipped once every lane has one
  if (_mm256_movemask_pd(r3) != 0) {
    const __m256d dl = _mm256_sub_pd(l, m.bLt);
    const __m256d near = _mm256_and_pd(_mm256_cmp_pd(dl, _mm256_set1_pd(level_tie), _CMP_LE_OQ),
                                       _mm256_cmp_pd(j, m.jL, _CMP_LT_OQ));
    const __m256d take = _mm256_and_pd(
        r3, _mm256_or_pd(_mm256_cmp_pd(dl, _mm256_set1_pd(-level_tie), _CMP_LT_OQ), near));
    m.bLt = avx2_blend(m.bLt, l, take);
    m.aL = avx2_blend(m.aL, cv, take);
    m.jL = avx2_blend(m.jL, j, take);
  }
}

/// How a block reads its corners: plain loads (lane i's cell at `start + i`), a window (every
/// lane's cell within 6 entries above `start`: two loads per table row and permutes), or
/// gathers.
enum class Avx2Path { consecutive, window, gather };

/// Permutes of the window path: for each lane, the 32-bit element pair of its corner and the
/// next one within the two loaded registers, and whether it lies in the upper one.
struct Avx2Window {
  __m256i i0, i1;
  __m256d up0, up1;
};

/// The element pairs (2 (r mod 4), 2 (r mod 4) + 1) of 64-bit lanes r, for vpermd.
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE __m256i avx2_pair(__m256i r) noexcept {
  const __m256i t = _mm256_slli_epi64(_mm256_and_si256(r, _mm256_set1_epi64x(3)), 1);
  return _mm256_or_si256(_mm256_or_si256(t, _mm256_slli_epi64(t, 32)),
                         _mm256_set1_epi64x(std::int64_t{1} << 32));
}

/// The window permutes for offsets `rel` (0..6 in the lanes that count) from the window start.
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE Avx2Window avx2_window(__m128i rel) noexcept {
  const __m256i r0 = _mm256_cvtepi32_epi64(rel);
  const __m256i r1 = _mm256_add_epi64(r0, _mm256_set1_epi64x(1));
  const __m256i three = _mm256_set1_epi64x(3);
  return {avx2_pair(r0), avx2_pair(r1), _mm256_castsi256_pd(_mm256_cmpgt_epi64(r0, three)),
          _mm256_castsi256_pd(_mm256_cmpgt_epi64(r1, three))};
}

/// Lane `first` of x in every lane.
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE __m128i avx2_broadcast_lane(__m128i x,
                                                                  __m128i first) noexcept {
  return _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(x), first));
}

/// Lane i of the eight doubles (lo, hi) at the element pair `idx` picks (upper register in `up`).
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE __m256d avx2_pick(__m256d lo, __m256d hi, __m256i idx,
                                                        __m256d up) noexcept {
  const __m256d a = _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(lo), idx));
  const __m256d b = _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(hi), idx));
  return _mm256_blendv_pd(a, b, up);
}

/// Multilinear interpolation of table `tb` at four points: their base offsets `base`, weights
/// `w`, the lanes `ok`, read along `path` from `start` (see Avx2Path); `dtb` the table's
/// differences along axis 0 (SimdTables), which the consecutive path reads instead of the
/// corners above.
template <std::size_t N, Avx2Path path>
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE __m256d avx2_interp(const double* __restrict tb,
                                                          const double* __restrict dtb,
                                                          std::int64_t start, const Avx2Window& win,
                                                          __m128i base, __m256d ok,
                                                          const Avx2Consts<N>& kc,
                                                          const __m256d* w) noexcept {
  constexpr std::size_t R = avx2_rows<N>;
  const __m256d zero = _mm256_setzero_pd();
  const __m128i one = _mm_set1_epi32(1);
  __m256d c[R];
  for (std::size_t r = 0; r < R; ++r) {
    __m256d a0, a1;
    const double* p = tb + start + kc.row_start[r];
    if constexpr (path == Avx2Path::consecutive) {
      // (the difference as a1 - a0 would compute it: the same value, one subtraction less)
      c[r] =
          _mm256_fmadd_pd(w[0], _mm256_loadu_pd(dtb + start + kc.row_start[r]), _mm256_loadu_pd(p));
      continue;
    } else if constexpr (path == Avx2Path::window) {
      const __m256d lo = _mm256_loadu_pd(p), hi = _mm256_loadu_pd(p + 4);
      a0 = avx2_pick(lo, hi, win.i0, win.up0);
      a1 = avx2_pick(lo, hi, win.i1, win.up1);
    } else {
      const __m128i i = _mm_add_epi32(base, kc.row_offset[r]);
      a0 = _mm256_mask_i32gather_pd(zero, tb, i, ok, 8);
      a1 = _mm256_mask_i32gather_pd(zero, tb, _mm_add_epi32(i, one), ok, 8);
    }
    c[r] = _mm256_fmadd_pd(w[0], _mm256_sub_pd(a1, a0), a0);
  }
  // then axis by axis: rows that differ in bit d-1 of their index differ in the cell of axis d
  for (std::size_t d = 1; d < N; ++d) {
    const std::size_t h = std::size_t{1} << (d - 1);
    for (std::size_t r = 0; r < R; r += 2 * h)
      c[r] = _mm256_fmadd_pd(w[d], _mm256_sub_pd(c[r + h], c[r]), c[r]);
  }
  return c[0];
}

/// The admission of one control's results for one block of 4 points (lanes `live`), as
/// `avx512_admit` does for 8: the next states into `v`, the stage cost into `ct`, and the lanes
/// (all bits set) that are feasible, finite and within the next stage's bounds.
template <std::size_t N, unsigned Clamp, std::size_t L>
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE __m256d
avx2_admit(const Avx2Consts<N>& kc, const double* __restrict slot, std::size_t t, __m256d live,
           __m256d (&v)[N], __m256d& ct, double* __restrict okv, double* __restrict nfv,
           SimdPathCounts& paths) noexcept {
  const __m256d zero = _mm256_setzero_pd();
  const double* cost = slot + N * L;
  const double* feas = slot + (N + 1) * L;
  const __m256d f =
      _mm256_and_pd(live, _mm256_cmp_pd(_mm256_loadu_pd(feas + t), zero, _CMP_NEQ_OQ));
  ct = _mm256_loadu_pd(cost + t);
  __m256d sum = ct;
  for (std::size_t d = 0; d < N; ++d) {
    v[d] = _mm256_loadu_pd(slot + d * L + t);
    sum = _mm256_add_pd(sum, v[d]);
  }
  // one test of the sum in the common case, the exact one per result only when it fails
  // (nf is all zeros unless that test fails: only then are its lanes taken out of f)
  __m256d nf = _mm256_and_pd(f, avx2_nonfinite(sum));
  __m256d ok = f;
  if (_mm256_movemask_pd(nf) != 0) [[unlikely]] {
    nf = avx2_nonfinite(ct);
    for (std::size_t d = 0; d < N; ++d) nf = _mm256_or_pd(nf, avx2_nonfinite(v[d]));
    nf = _mm256_and_pd(nf, f);
    paths.nonfinite +=
        static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(_mm256_movemask_pd(nf))));
    ok = _mm256_andnot_pd(nf, f);
  }
  for (std::size_t d = 0; d < N; ++d) {
    // as std::min(std::max(v, lo), hi): NaN stays NaN and fails both bounds
    if constexpr ((Clamp & clamp_grid) != 0)
      v[d] = _mm256_min_pd(kc.clamp_hi[d], _mm256_max_pd(kc.clamp_lo[d], v[d]));
    ok = _mm256_and_pd(ok, _mm256_cmp_pd(v[d], kc.next_lo[d], _CMP_GE_OQ));
    ok = _mm256_and_pd(ok, _mm256_cmp_pd(v[d], kc.next_hi[d], _CMP_LE_OQ));
    // the boundary-line method: between the lines with slack, then onto them
    if constexpr ((Clamp & clamp_lines) != 0)
      v[d] = _mm256_min_pd(kc.line_hi[d], _mm256_max_pd(kc.line_lo[d], v[d]));
  }
  if (okv) {
    const __m256d one = _mm256_set1_pd(1.0);
    const __m256i lanes = _mm256_castpd_si256(live);
    _mm256_maskstore_pd(okv + t, lanes, _mm256_and_pd(ok, one));
    _mm256_maskstore_pd(nfv + t, lanes, _mm256_and_pd(nf, one));
  }
  return ok;
}

/// The cell and weight of axis d (non-uniform) at four points, as `avx512_lookup` computes
/// them for eight (with gathers: reading the tables as windows gained nothing here).
template <std::size_t N>
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE void avx2_lookup(const SimdAxes<N>& ax,
                                                       const Avx2Consts<N>& kc, std::size_t d,
                                                       __m256d ok, __m256d v, __m128i& cell,
                                                       __m256d& w) noexcept {
  const __m256d x =
      _mm256_blendv_pd(kc.lo[d], _mm256_min_pd(kc.hi[d], _mm256_max_pd(kc.lo[d], v)), ok);
  const __m128i bin = _mm256_cvttpd_epi32(
      _mm256_min_pd(kc.bin_max[d], _mm256_mul_pd(_mm256_sub_pd(x, kc.lo[d]), kc.bin_inv[d])));
  // (masked gathers with every lane set: GCC 12 reports the unmasked ones' undefined source
  // as uninitialized, its bug 105593)
  const __m128i all = _mm_set1_epi32(-1);
  const __m256d zero = _mm256_setzero_pd(), every = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
  const __m128i i0 = _mm_mask_i32gather_epi32(_mm_setzero_si128(), ax.bin_cell[d], bin, all, 4);
  // x in cell i0, or in i0 + 1 where it reaches breakpoint i0 + 1 (not the last one): the
  // next breakpoint, then the cell's other end
  const __m256d next =
      _mm256_mask_i32gather_pd(zero, ax.points[d], _mm_add_epi32(i0, _mm_set1_epi32(1)), every, 8);
  const __m256d inner =
      _mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm_cmplt_epi32(i0, kc.last_cell[d])));
  const __m256d up = _mm256_and_pd(inner, _mm256_cmp_pd(x, next, _CMP_GE_OQ));
  const __m128i up1 = _mm256_cvttpd_epi32(_mm256_and_pd(up, _mm256_set1_pd(1.0)));  // 1 / 0
  const __m256d other = _mm256_mask_i32gather_pd(
      zero, ax.points[d], _mm_add_epi32(i0, _mm_add_epi32(up1, up1)), every, 8);
  const __m256d p0 = _mm256_blendv_pd(other, next, up);
  const __m256d p1 = _mm256_blendv_pd(next, other, up);
  cell = _mm_add_epi32(i0, up1);
  w = _mm256_div_pd(_mm256_sub_pd(x, p0), _mm256_sub_pd(p1, p0));
}

/// The path along which a block's tables are read (Avx2Path), from the table offsets `based` of
/// the lanes' first corners (whole numbers in doubles) and the reachable lanes `okbits`:
/// consecutive where every reachable lane i has its base at start + i, window where each lies
/// within 6 entries above the first reachable lane's, both only where the loads stay inside the
/// table; gathers otherwise. Sets `start` (the first reachable lane's base, or lane 0's less
/// its index), and `win` and `base` where the path needs them.
template <std::size_t N>
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE Avx2Path avx2_select_path(const Avx2Consts<N>& kc,
                                                                __m256d based, int okbits,
                                                                std::int64_t& start,
                                                                Avx2Window& win, __m128i& base,
                                                                SimdPathCounts& paths) noexcept {
  const auto fl = static_cast<std::uint64_t>(__builtin_ctz(static_cast<unsigned>(okbits)));
  const __m256d rel = _mm256_sub_pd(based, _mm256_set_pd(3, 2, 1, 0));
  // (every lane reachable, the common case: lane 0 by an immediate permute)
  const __m256d f0 =
      okbits == 0xF
          ? _mm256_permute4x64_pd(rel, 0)
          : _mm256_castps_pd(_mm256_permutevar8x32_ps(
                _mm256_castpd_ps(rel),
                _mm256_set1_epi64x(static_cast<std::int64_t>(((2 * fl + 1) << 32) | (2 * fl)))));
  const int same = _mm256_movemask_pd(_mm256_cmp_pd(rel, f0, _CMP_EQ_OQ));
  start = static_cast<std::int64_t>(_mm256_cvtsd_f64(f0));
  if ((same & okbits) == okbits && start >= 0 && start <= kc.consecutive_end) {
    ++paths.consecutive;  // (a window block too: avx2_add_counts adds it there)
    return Avx2Path::consecutive;
  }
  base = _mm256_cvttpd_epi32(based);
  const __m128i first = _mm_set1_epi32(static_cast<int>(fl));
  const __m128i b0 = avx2_broadcast_lane(base, first);
  const __m128i off = _mm_sub_epi32(base, b0);  // below the first: huge as unsigned
  const __m128i six = _mm_set1_epi32(6);
  const int near = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(_mm_max_epu32(off, six), six)));
  start = _mm_cvtsi128_si32(b0);
  if ((near & okbits) == okbits && start <= kc.window_end) {
    win = avx2_window(off);
    ++paths.window;
    return Avx2Path::window;
  }
  ++paths.gather;
  return Avx2Path::gather;
}

/// One control for one block of 4 points (lanes `live`): admission (avx2_admit), cells,
/// corners, blend, and the update of the running minima `m`, as `avx512_block` does for 8.
template <std::size_t N, bool Level, unsigned Clamp, std::size_t L, bool Uniform = false>
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE void avx2_block(
    const SimdAxes<N>& ax, const Avx2Consts<N>& kc, const double* __restrict slot, std::size_t t,
    __m256d live, const double* __restrict jn, const double* __restrict ln,
    const double* __restrict dj, const double* __restrict dl, __m256d tol, __m256d cv, Avx2Block& m,
    double* __restrict okv, double* __restrict nfv, SimdPathCounts& paths) noexcept {
  __m256d v[N], ct;
  const __m256d ok = avx2_admit<N, Clamp, L>(kc, slot, t, live, v, ct, okv, nfv, paths);
  const int okbits = _mm256_movemask_pd(ok);
  // counted from the mask's bits (a vector of counts did not fit the registers: a spill and a
  // reload per control)
  paths.reachable += static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(okbits)));
  if (okbits == 0) return;  // no point of the block reaches the next grid: nothing changes
  const __m256d zero = _mm256_setzero_pd();

  // cells and weights, as in the AVX-512 kernel (those of masked lanes are never used). The
  // cells stay doubles (whole numbers) until a path needs them as integers: the common,
  // consecutive path then needs no conversions to and from integers (two instructions each on
  // Zen) and no integer multiply. floor = truncation here, as the value is >= 0; + 0 makes a
  // cell of -0 (a next state of -0 on a lower bound of +0) +0, so that its weight keeps the
  // sign it had when the cell was an integer.
  __m256d fc[N];
  __m256d w[N];
  for (std::size_t d = 0; d < N; ++d) {
    if (!Uniform && ax.points[d] != nullptr) {
      __m128i c;
      avx2_lookup(ax, kc, d, ok, v[d], c, w[d]);
      fc[d] = _mm256_cvtepi32_pd(c);
      continue;
    }
    const __m256d tt = _mm256_min_pd(
        kc.cell_hi[d],
        _mm256_max_pd(zero, _mm256_mul_pd(_mm256_sub_pd(v[d], kc.lo[d]), kc.inv_step[d])));
    fc[d] = _mm256_add_pd(_mm256_round_pd(_mm256_min_pd(kc.max_cell[d], tt),
                                          _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC),
                          zero);
    w[d] = _mm256_sub_pd(tt, fc[d]);
  }
  // the table offset of each lane's first corner, exact in a double (tables of < 2^31 points)
  __m256d based = fc[0];
  for (std::size_t d = 1; d < N; ++d) based = _mm256_fmadd_pd(fc[d], kc.stride_pd[d], based);
  std::int64_t start = 0;
  Avx2Window win{};
  __m128i base = _mm_setzero_si128();
  const Avx2Path path = avx2_select_path(kc, based, okbits, start, win, base, paths);
  // one branch per path around both tables' reads (the path a template argument, as in the
  // AVX-512 kernel: with it a run-time value, each read tested it again)
  constexpr Avx2Path consecutive = Avx2Path::consecutive, window = Avx2Path::window,
                     gather = Avx2Path::gather;
  __m256d j, l = zero;
  if (path == consecutive) {
    j = avx2_interp<N, consecutive>(jn, dj, start, win, base, ok, kc, w);
    if constexpr (Level) l = avx2_interp<N, consecutive>(ln, dl, start, win, base, ok, kc, w);
  } else if (path == window) {
    j = avx2_interp<N, window>(jn, dj, start, win, base, ok, kc, w);
    if constexpr (Level) l = avx2_interp<N, window>(ln, dl, start, win, base, ok, kc, w);
  } else {
    j = avx2_interp<N, gather>(jn, dj, start, win, base, ok, kc, w);
    if constexpr (Level) l = avx2_interp<N, gather>(ln, dl, start, win, base, ok, kc, w);
  }
  j = _mm256_add_pd(ct, j);
  // updates where a control is strictly better (the first minimum wins, as in the portable
  // pass); only reachable points (ok) take part
  if constexpr (Level) {
    avx2_level_update(m, ok, l, j, cv, tol);
  } else {
    (void)ln, (void)dl;
    (void)tol;
    avx2_update(m.bJ, m.aJ, ok, j, cv);
  }
}

/// Adds the counts of one call, whose `window` leaves out the consecutive blocks (one counter
/// less to increment per control).
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE void avx2_add_counts(SimdPathCounts& paths,
                                                           const SimdPathCounts& c) noexcept {
  paths.window += c.window + c.consecutive;
  paths.gather += c.gather;
  paths.consecutive += c.consecutive;
  paths.reachable += c.reachable;
  paths.nonfinite += c.nonfinite;
}

/// Pass 2 over one segment of `len` points for a batch of `nb` controls, with the layout and
/// meaning of `pass2_avx512` (one to four states).
template <std::size_t N, bool Level, unsigned Clamp, std::size_t L>
[[gnu::noinline]] DPEMS_AVX2_TARGET void pass2_avx2(
    const SimdAxes<N>& ax, const double* __restrict batch, const double* __restrict controls,
    std::size_t nb, std::size_t len, const double* __restrict jn, const double* __restrict ln,
    const double* __restrict dj, const double* __restrict dl, double ltol, const SimdMinima& mins,
    double* __restrict okv, double* __restrict nfv, SimdPathCounts& paths) noexcept {
  static_assert(N >= 1 && N <= 4, "pass2_avx2: one to four states");
  static_assert(L % 4 == 0, "pass2_avx2: segments are whole vectors");
  const __m256d tol = _mm256_set1_pd(ltol);
  SimdPathCounts counts;  // a local: stores through `paths` would alias the tables for GCC
  const Avx2Consts<N> kc(ax);
  for (std::size_t t = 0; t < len; t += 4) {
    const __m256d live = avx2_live(len, t);
    Avx2Block m = avx2_load_block<Level>(mins, t);
    for (std::size_t b = 0; b < nb; ++b)
      avx2_block<N, Level, Clamp, L>(ax, kc, batch + b * (N + 2) * L, t, live, jn, ln, dj, dl, tol,
                                     _mm256_set1_pd(controls[b]), m, okv, nfv, counts);
    avx2_store_block<Level>(mins, t, m);
  }
  avx2_add_counts(paths, counts);
}

/// Passes 1 and 2 fused per block of 4 points, as `fused_avx512`: the model (`block.run<4>`)
/// is inlined here and so compiled for AVX2 in any build.
template <std::size_t N, bool Level, unsigned Clamp, bool Uniform, class Block>
DPEMS_AVX2_TARGET DPEMS_KERNEL_INLINE void fused_avx2_run(
    const SimdAxes<N>& ax, const Block& block, const double* __restrict controls, std::size_t nb,
    std::size_t len, const double* __restrict jn, const double* __restrict ln,
    const double* __restrict dj, const double* __restrict dl, double ltol, const SimdMinima& mins,
    SimdPathCounts& paths) {
  // A point-split model runs for 8 points at once (two vectors; its per-control set-up,
  // broadcasts and flags, then serves 8 points, as in the AVX-512 kernel), a vector step for 4
  // (avx2_model_points); pass 2 for each 4 in turn. (The block reads B entries from t.)
  constexpr std::size_t B = avx2_model_points<Block>;
  const __m256d tol = _mm256_set1_pd(ltol);
  const Avx2Consts<N> kc(ax);
  SimdPathCounts counts;
  for (std::size_t t = 0; t < len; t += B) {
    alignas(32) double out[fused_batch][(N + 2) * B];
    block.template run<B>(t, nb, out);
    for (std::size_t h = 0; h < B && t + h < len; h += 4) {
      // every lane live: the block's feasibility flags are 0 past len (the caller's bounds
      // flags are), so those lanes are never admitted (one and less per control)
      const __m256d live = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
      Avx2Block blk = avx2_load_block<Level>(mins, t + h);
      for (std::size_t b = 0; b < nb; ++b)
        avx2_block<N, Level, Clamp, B, Uniform>(ax, kc, out[b], h, live, jn, ln, dj, dl, tol,
                                                _mm256_set1_pd(controls[b]), blk, nullptr, nullptr,
                                                counts);
      avx2_store_block<Level>(mins, t + h, blk);
    }
  }
  avx2_add_counts(paths, counts);
}

/// Passes 1 and 2 fused, as `fused_avx512`: the model (`block.run`, for 8 or 4 points) is
/// inlined here and so compiled for AVX2 in any build; pass 2 runs 4 points at a time. Grids of
/// uniform axes only (the common case) run a copy without the per-control test for looked-up axes.
template <std::size_t N, bool Level, unsigned Clamp, class Block>
[[gnu::noinline]] DPEMS_AVX2_TARGET void fused_avx2(
    const SimdAxes<N>& ax, const Block& block, const double* __restrict controls, std::size_t nb,
    std::size_t len, const double* __restrict jn, const double* __restrict ln,
    const double* __restrict dj, const double* __restrict dl, double ltol, const SimdMinima& mins,
    SimdPathCounts& paths) {
  static_assert(N >= 1 && N <= 4, "fused_avx2: one to four states");
  bool uniform = true;
  for (std::size_t d = 0; d < N; ++d) uniform = uniform && ax.points[d] == nullptr;
  if (uniform)
    fused_avx2_run<N, Level, Clamp, true>(ax, block, controls, nb, len, jn, ln, dj, dl, ltol, mins,
                                          paths);
  else
    fused_avx2_run<N, Level, Clamp, false>(ax, block, controls, nb, len, jn, ln, dj, dl, ltol, mins,
                                           paths);
}

}  // namespace dpems::detail

#endif
