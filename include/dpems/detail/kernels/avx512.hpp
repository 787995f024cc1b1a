#pragma once
/// \file detail/kernels/avx512.hpp
/// Pass 2 of the backward kernel written with AVX-512 intrinsics, for one to four states:
/// bounds check, multilinear interpolation of the next cost-to-go (and level set), running
/// minima, eight points at a time. Uniform axes compute their cells; non-uniform ones look
/// them up (AxisLookup).
///
/// The corners of neighbouring points are neighbouring cells (physical dynamics move every
/// point of a row by about the same amount), so instead of gathering each corner the kernel
/// reads them as vectors: when the eight points lie in eight consecutive cells of one row, with
/// plain unaligned loads; when they lie within 15 cells of one row, with two contiguous loads
/// per table row from the first point's cell and `vpermt2pd`. Otherwise (cells further apart,
/// different rows of the second axis, the end of the table) it gathers. All three paths use
/// the same arithmetic, so the result does not depend on which path a block took.
///
/// Built on x86-64 with GCC or clang unless `DPEMS_NO_AVX512` is defined. When the translation
/// unit targets AVX-512 F and DQ (e.g. `-march=native` on such a machine) it is ordinary code;
/// otherwise its functions carry `target("avx512f,avx512dq")` and the engine calls them only
/// when the CPU reports both (`avx512_available()`, checked once), so a portable binary takes
/// the fast path on AVX-512 machines and the portable pass 2 elsewhere.

#if !defined(DPEMS_NO_AVX512) && defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define DPEMS_HAVE_AVX512_PASS2 1
#if defined(__AVX512F__) && defined(__AVX512DQ__)
#define DPEMS_AVX512_TARGET
#else
#define DPEMS_AVX512_TARGET [[gnu::target("avx512f,avx512dq")]]
#endif

#include <immintrin.h>

#include <cstddef>
#include <cstdint>

#include "dpems/detail/kernels/simd_common.hpp"

// GCC 12's AVX-512 headers start min/max/... from `_mm512_undefined_pd()`, which -Wall reports
// as (maybe-)uninitialized once inlined (GCC bug 105593, fixed in GCC 13; the sanitizer builds
// say "is used uninitialized"): silenced for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace dpems::detail {

/// True when the CPU executes AVX-512 F and DQ (always, when the compiler targets them).
inline bool avx512_available() noexcept {
#if defined(__AVX512F__) && defined(__AVX512DQ__)
  return true;
#else
  static const bool ok = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq");
  return ok;
#endif
}

/// How a block of 8 points reads its corners (see the file comment).
enum class Avx512Path { consecutive, window, gather };

/// Rows of axis 0 that a point's corners span: one per corner of axes 1..N-1 (bit d-1 of the
/// row's index: the upper cell of axis d).
template <std::size_t N>
inline constexpr std::size_t avx512_rows = std::size_t{1} << (N - 1);

/// Multilinear interpolation of table `tb` at eight points, their corners read along path P:
/// from `start` (the first reachable point's cell in its row) as plain loads (consecutive) or
/// two loads per row and `vpermt2pd` with the lanes' offsets `rel` / `rel1` (window), or
/// gathered at `base` for the lanes `m`; the corner rows `row_start[r]` apart; weights `w`.
template <std::size_t N, Avx512Path P>
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE __m512d
avx512_interp(const double* __restrict tb, const double* __restrict dtb, std::int64_t start,
              __m512i rel, __m512i rel1, __mmask8 m, __m512i base, const std::int64_t* row_start,
              const __m512d* w) noexcept {
  constexpr std::size_t R = avx512_rows<N>;
  __m512d c[R];
  for (std::size_t r = 0; r < R; ++r) {
    __m512d a0, a1;
    if constexpr (P == Avx512Path::consecutive) {
      // (the difference as a1 - a0 would compute it: the same value, one subtraction less)
      const std::int64_t o = start + row_start[r];
      c[r] = _mm512_fmadd_pd(w[0], _mm512_loadu_pd(dtb + o), _mm512_loadu_pd(tb + o));
      continue;
    } else if constexpr (P == Avx512Path::window) {
      const double* p = tb + start + row_start[r];
      const __m512d lo = _mm512_loadu_pd(p), hi = _mm512_loadu_pd(p + 8);
      a0 = _mm512_permutex2var_pd(lo, rel, hi);
      a1 = _mm512_permutex2var_pd(lo, rel1, hi);
    } else {
      const __m512d z = _mm512_setzero_pd();
      const __m512i b = _mm512_add_epi64(base, _mm512_set1_epi64(row_start[r]));
      a0 = _mm512_mask_i64gather_pd(z, m, b, tb, 8);
      a1 = _mm512_mask_i64gather_pd(z, m, _mm512_add_epi64(b, _mm512_set1_epi64(1)), tb, 8);
    }
    c[r] = _mm512_fmadd_pd(w[0], _mm512_sub_pd(a1, a0), a0);
  }
  // then axis by axis: rows that differ in bit d-1 of their index differ in the cell of axis d
  for (std::size_t d = 1; d < N; ++d) {
    const std::size_t h = std::size_t{1} << (d - 1);
    for (std::size_t r = 0; r < R; r += 2 * h)
      c[r] = _mm512_fmadd_pd(w[d], _mm512_sub_pd(c[r + h], c[r]), c[r]);
  }
  (void)start, (void)rel, (void)rel1, (void)m, (void)base, (void)dtb;
  return c[0];
}

/// Leaves AVX-512 code for the caller's: `vzeroupper`, which GCC 12 does not emit at the end of
/// `target("avx512f")` functions. Without it the x86-64 baseline (SSE) code that runs next —
/// the model pass, the boundary-line search, the forward pass — ran with the upper halves
/// of the vector registers dirty, and study A with the boundary line took 0.075 s against
/// 0.040 s on the AVX2 kernel (whose functions GCC does end with it).
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE void avx512_leave() noexcept { _mm256_zeroupper(); }

/// The sum of the eight lanes (a count of reachable points).
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE std::size_t avx512_lane_sum(__m512i v) noexcept {
  return static_cast<std::size_t>(_mm512_reduce_add_epi64(v));
}

/// Takes `val` (and control `cv` as argmin) where it is strictly below `best` in the lanes of
/// `take`; returns those lanes.
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE __mmask8 avx512_update(__m512d& best, __m512d& arg,
                                                               __mmask8 take, __m512d val,
                                                               __m512d cv) noexcept {
  const __mmask8 better = _mm512_mask_cmp_pd_mask(take, val, best, _CMP_LT_OQ);
  best = _mm512_mask_mov_pd(best, better, val);
  arg = _mm512_mask_mov_pd(arg, better, cv);
  return better;
}

/// Running minima of one block of 8 points, held in registers while a batch of controls runs;
/// `rule3`: the lanes that have no control within the tolerance yet (see Minima).
struct Avx512Block {
  __m512d bJ, aJ, bJt, aJt, bL, aL, jL, bLt;
  __mmask8 rule3;
};

/// Rules 1 and 2 of the level set's update (avx512_level_update): the best cost strictly inside
/// the level set and within the tolerance (lanes `in_tol`); returns the lanes that took this
/// control under rule 2.
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE __mmask8 avx512_rules12(Avx512Block& m, __mmask8 in_tol,
                                                                __m512d l, __m512d j,
                                                                __m512d cv) noexcept {
  avx512_update(m.bJ, m.aJ, _mm512_mask_cmp_pd_mask(in_tol, l, _mm512_setzero_pd(), _CMP_LE_OQ), j,
                cv);
  return avx512_update(m.bJt, m.aJt, in_tol, j, cv);
}

/// The level set's update of the running minima `m` by one control (value j, level l, index
/// cv) in the lanes `ok`: rules 1 and 2 where a lane is within the tolerance, the plain minimum
/// of the level, and rule 3 in the lanes that have no control within the tolerance yet.
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE void avx512_level_update(Avx512Block& m, __mmask8 ok,
                                                                 __m512d l, __m512d j, __m512d cv,
                                                                 __m512d tol) noexcept {
  // rules 1 and 2 only where a lane is within the tolerance (tol >= 0: inside the level set
  // is within it too), which no lane of an unreachable block ever is
  const __mmask8 in_tol = _mm512_mask_cmp_pd_mask(ok, l, tol, _CMP_LE_OQ);
  if (m.rule3 == 0) {  // every lane has a control within the tolerance: no rule 3, no tests
    avx512_rules12(m, in_tol, l, j, cv);
    m.bL = _mm512_mask_min_pd(m.bL, ok, l, m.bL);
    return;
  }
  const __mmask8 r3 = static_cast<__mmask8>(m.rule3 & ok);  // (before this control)
  if (in_tol != 0) m.rule3 = static_cast<__mmask8>(m.rule3 & ~avx512_rules12(m, in_tol, l, j, cv));
  m.bL = _mm512_mask_min_pd(m.bL, ok, l, m.bL);  // (as std::min(bL, l))
  // rule 3 where no control is within the tolerance yet: a smaller level, or a tie (within
  // level_tie) at a lower cost, as the portable pass
  if (r3 != 0) {
    // dl < -level_tie where dl + level_tie has its sign bit, dl <= level_tie where
    // level_tie - dl has none (dl is not NaN: l is finite), as compares would say; the take:
    // the first, or not the second's sign bit in the lanes where the cost is lower (one
    // compare and one mask move instead of three compares and an or, as avx512_admit)
    const __m512d dl = _mm512_sub_pd(l, m.bLt);
    const __m512i strict = _mm512_castpd_si512(_mm512_add_pd(dl, _mm512_set1_pd(level_tie)));
    const __m512i far = _mm512_castpd_si512(_mm512_sub_pd(_mm512_set1_pd(level_tie), dl));
    const __mmask8 cheaper = _mm512_mask_cmp_pd_mask(r3, j, m.jL, _CMP_LT_OQ);
    const __m512i t = _mm512_mask_ternarylogic_epi64(strict, cheaper, far, strict, 0xF3);
    const __mmask8 take = static_cast<__mmask8>(r3 & _mm512_movepi64_mask(t));
    m.bLt = _mm512_mask_mov_pd(m.bLt, take, l);
    m.aL = _mm512_mask_mov_pd(m.aL, take, cv);
    m.jL = _mm512_mask_mov_pd(m.jL, take, j);
  }
}

/// The running minima of the block at point t.
template <bool Level>
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE Avx512Block avx512_load_block(const SimdMinima& mins,
                                                                      std::size_t t) noexcept {
  Avx512Block m{};
  m.bJ = _mm512_load_pd(mins.bJ + t);
  m.aJ = _mm512_load_pd(mins.aJ + t);
  if constexpr (Level) {
    m.bJt = _mm512_load_pd(mins.bJt + t);
    m.aJt = _mm512_load_pd(mins.aJt + t);
    m.bL = _mm512_load_pd(mins.bL + t);
    m.aL = _mm512_load_pd(mins.aL + t);
    m.jL = _mm512_load_pd(mins.jL + t);
    m.bLt = _mm512_load_pd(mins.bLt + t);
    m.rule3 = _mm512_cmp_pd_mask(m.aJt, _mm512_setzero_pd(), _CMP_LT_OQ);
  }
  return m;
}

/// Stores the running minima of the block at point t.
template <bool Level>
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE void avx512_store_block(const SimdMinima& mins,
                                                                std::size_t t,
                                                                const Avx512Block& m) noexcept {
  _mm512_store_pd(mins.bJ + t, m.bJ);
  _mm512_store_pd(mins.aJ + t, m.aJ);
  if constexpr (Level) {
    _mm512_store_pd(mins.bJt + t, m.bJt);
    _mm512_store_pd(mins.aJt + t, m.aJt);
    _mm512_store_pd(mins.bL + t, m.bL);
    _mm512_store_pd(mins.aL + t, m.aL);
    _mm512_store_pd(mins.jL + t, m.jL);
    _mm512_store_pd(mins.bLt + t, m.bLt);
  }
}

/// The lanes of the block at point t of a segment of `len` points.
inline __mmask8 avx512_live(std::size_t len, std::size_t t) noexcept {
  const std::size_t rem = len - t;
  return static_cast<__mmask8>(rem >= 8 ? 0xFFU : (1U << rem) - 1U);
}

/// Adds the counts of one call (`c`, kept in a local: stores through `paths` would alias the
/// tables for GCC) and the reachable points counted in the lanes of `reach` to `paths`.
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE void avx512_add_counts(SimdPathCounts& paths,
                                                               const SimdPathCounts& c,
                                                               __m512i reach) noexcept {
  paths.window += c.window;
  paths.gather += c.gather;
  paths.consecutive += c.consecutive;
  paths.reachable += avx512_lane_sum(reach);
  paths.nonfinite += c.nonfinite;
}

/// The loop constants of `SimdAxes` as vectors, made once per call (broadcasts inside the
/// loop would compete with the compares and permutes for the one port that runs them).
template <std::size_t N>
struct Avx512Consts {
  __m512d lo[N], inv_step[N], max_cell[N], cell_hi[N], clamp_lo[N], clamp_hi[N];
  __m512d next_lo[N], next_hi[N], line_lo[N], line_hi[N];
  __m512d hi[N], bin_inv[N], bin_max[N];  ///< non-uniform axes (avx512_lookup)
  __m512i last_cell[N];                   ///< non-uniform axes: the last cell
  DPEMS_AVX512_TARGET explicit Avx512Consts(const SimdAxes<N>& ax) noexcept {
    for (std::size_t d = 0; d < N; ++d) {
      lo[d] = _mm512_set1_pd(ax.lo[d]);
      hi[d] = _mm512_set1_pd(ax.hi[d]);
      bin_inv[d] = _mm512_set1_pd(ax.bin_inv[d]);
      bin_max[d] = _mm512_set1_pd(ax.bin_max[d]);
      // (only a looked-up axis has one: max_cell of a one-point axis is out of range)
      last_cell[d] =
          _mm512_set1_epi64(ax.points[d] ? static_cast<std::int64_t>(ax.max_cell[d]) : 0);
      inv_step[d] = _mm512_set1_pd(ax.inv_step[d]);
      max_cell[d] = _mm512_set1_pd(ax.max_cell[d]);
      cell_hi[d] = _mm512_set1_pd(ax.max_cell[d] + 1.0);
      clamp_lo[d] = _mm512_set1_pd(ax.clamp_lo[d]);
      clamp_hi[d] = _mm512_set1_pd(ax.clamp_hi[d]);
      // (a zero bound as -0 below and +0 above: then v - lo and hi - v are +0, not -0, where v
      // is a zero of either sign on the bound; see avx512_admit)
      next_lo[d] = _mm512_set1_pd(ax.next_lo[d] == 0.0 ? -0.0 : ax.next_lo[d]);
      next_hi[d] = _mm512_set1_pd(ax.next_hi[d] == 0.0 ? 0.0 : ax.next_hi[d]);
      line_lo[d] = _mm512_set1_pd(ax.line_lo[d]);
      line_hi[d] = _mm512_set1_pd(ax.line_hi[d]);
    }
    for (std::size_t r = 0; r < avx512_rows<N>; ++r) {
      std::int64_t off = 0;
      for (std::size_t d = 1; d < N; ++d)
        if ((r >> (d - 1)) & 1U) off += ax.stride[d];
      row_start[r] = off;
      span = off > span ? off : span;
    }
  }
  std::int64_t row_start[avx512_rows<N>];  ///< table offset of each corner row
  std::int64_t span = 0;                   ///< the largest row offset
};

/// The cell and weight of axis d (non-uniform, AxisLookup) at the eight points `v` whose lanes
/// `ok` are reachable (the others take the first reachable one's point): v clamped to the axis,
/// its bin's cell, one more where v reaches the next breakpoint (unless that is the last), and
/// the portable pass's weight. Neighbouring points lie in neighbouring bins and cells, so the
/// tables are read as the corners are (avx512_block): two loads and a permute when the eight
/// bins lie within 32 of the first point's, two loads and permutes when the cells lie within
/// 14; gathers otherwise.
template <std::size_t N>
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE void avx512_lookup(const SimdAxes<N>& ax,
                                                           const Avx512Consts<N>& kc, std::size_t d,
                                                           __mmask8 ok, __m512d v, __m512i& cell,
                                                           __m512d& w) noexcept {
  const __m512i first = _mm512_set1_epi64(__builtin_ctz(static_cast<unsigned>(ok)));
  const __m512d xc = _mm512_min_pd(kc.hi[d], _mm512_max_pd(kc.lo[d], v));
  const __m512d x = _mm512_mask_mov_pd(_mm512_permutexvar_pd(first, xc), ok, xc);
  const __m512i bin = _mm512_cvttpd_epi64(
      _mm512_min_pd(kc.bin_max[d], _mm512_mul_pd(_mm512_sub_pd(x, kc.lo[d]), kc.bin_inv[d])));
  const __m512i one = _mm512_set1_epi64(1), two = _mm512_set1_epi64(2);
  const __m512i b0 = _mm512_permutexvar_epi64(first, bin);
  const __m512i rb = _mm512_sub_epi64(bin, b0);  // below the first: huge as unsigned
  __m512i i0;
  if (_mm512_cmpgt_epu64_mask(rb, _mm512_set1_epi64(31)) == 0) {
    const std::int32_t* tb = ax.bin_cell[d] + _mm_cvtsi128_si64(_mm512_castsi512_si128(b0));
    const __m512i idx = _mm512_castsi256_si512(_mm512_cvtepi64_epi32(rb));
    i0 = _mm512_cvtepi32_epi64(_mm512_castsi512_si256(
        _mm512_permutex2var_epi32(_mm512_loadu_si512(tb), idx, _mm512_loadu_si512(tb + 16))));
  } else {
    i0 = _mm512_cvtepi32_epi64(_mm512_i64gather_epi32(bin, ax.bin_cell[d], 4));
  }
  // x in cell i0, or in i0 + 1 where it reaches breakpoint i0 + 1 (not the last one); the
  // breakpoints: the next one, and the cell's other end
  const __mmask8 inner = _mm512_cmplt_epi64_mask(i0, kc.last_cell[d]);
  const __m512i c0 = _mm512_permutexvar_epi64(first, i0);
  const __m512i rc = _mm512_sub_epi64(i0, c0);
  __m512d next, other;
  __mmask8 up;
  if (_mm512_cmpgt_epu64_mask(rc, _mm512_set1_epi64(13)) == 0) {
    const double* pp = ax.points[d] + _mm_cvtsi128_si64(_mm512_castsi512_si128(c0));
    const __m512d lo8 = _mm512_loadu_pd(pp), hi8 = _mm512_loadu_pd(pp + 8);
    next = _mm512_permutex2var_pd(lo8, _mm512_add_epi64(rc, one), hi8);
    up = _mm512_mask_cmp_pd_mask(inner, x, next, _CMP_GE_OQ);
    other = _mm512_permutex2var_pd(lo8, _mm512_mask_add_epi64(rc, up, rc, two), hi8);
  } else {
    next = _mm512_i64gather_pd(_mm512_add_epi64(i0, one), ax.points[d], 8);
    up = _mm512_mask_cmp_pd_mask(inner, x, next, _CMP_GE_OQ);
    other = _mm512_i64gather_pd(_mm512_mask_add_epi64(i0, up, i0, two), ax.points[d], 8);
  }
  const __m512d p0 = _mm512_mask_mov_pd(other, up, next);
  const __m512d p1 = _mm512_mask_mov_pd(next, up, other);
  cell = _mm512_mask_add_epi64(i0, up, i0, one);
  w = _mm512_div_pd(_mm512_sub_pd(x, p0), _mm512_sub_pd(p1, p0));
}

/// The admission of one control's results for one block of 8 points (lanes `live`): loads the
/// next states into `v` (clamped to the grid and onto the lines as `Clamp` asks) and the stage
/// cost into `ct`, and returns the lanes that are feasible, finite and within the next stage's
/// bounds. Those are counted in the lanes of `reach`, non-finite results in `paths`; `okv` /
/// `nfv` take the flags when given.
template <std::size_t N, unsigned Clamp, std::size_t L>
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE __mmask8
avx512_admit(const Avx512Consts<N>& kc, const double* __restrict slot, std::size_t t, __mmask8 live,
             __m512d (&v)[N], __m512d& ct, __m512i& reach, double* __restrict okv,
             double* __restrict nfv, SimdPathCounts& paths) noexcept {
  constexpr int nonfinite = 0x01 | 0x08 | 0x10 | 0x80;  // QNaN, +inf, -inf, SNaN
  const __m512d zero = _mm512_setzero_pd();
  const double* cost = slot + N * L;
  const double* feas = slot + (N + 1) * L;
  const __m512d fv = _mm512_loadu_pd(feas + t);
  ct = _mm512_loadu_pd(cost + t);
  __m512d sum = ct;
  for (std::size_t d = 0; d < N; ++d) {
    v[d] = _mm512_loadu_pd(slot + d * L + t);
    sum = _mm512_add_pd(sum, v[d]);
  }
  // The sum of the results is finite unless one of them is not (or it overflows): one
  // classification in the common case, the exact one per result only when it fails.
  // (over the live lanes; only the feasible ones count, sorted out when one is not finite)
  __mmask8 nf = _mm512_mask_fpclass_pd_mask(live, sum, nonfinite);
  if (nf != 0) [[unlikely]] {
    const __mmask8 f = _mm512_mask_cmp_pd_mask(live, fv, zero, _CMP_NEQ_OQ);
    nf = _mm512_mask_fpclass_pd_mask(f, ct, nonfinite);
    for (std::size_t d = 0; d < N; ++d)
      nf = static_cast<__mmask8>(nf | _mm512_mask_fpclass_pd_mask(f, v[d], nonfinite));
    paths.nonfinite += static_cast<std::size_t>(__builtin_popcount(nf));
  }
  // The bounds: lo <= v <= hi where v - lo and hi - v have no sign bit, for every finite v
  // (the others are out already): a difference is negative exactly where the compare fails,
  // and +0 where v is on the bound (a zero bound signed for that, Avx512Consts). The flag
  // (1.0 or 0.0) is 0 where flag - 0.5 is negative. The sign bits of all these or-ed together,
  // then one move into a mask instead of 2N + 1 compares: the kernel is bound by the pipe that
  // makes masks (docs/performance-log.md, "Session 24").
  __m512i outside = _mm512_castpd_si512(_mm512_sub_pd(fv, _mm512_set1_pd(0.5)));
  for (std::size_t d = 0; d < N; ++d) {
    // as std::min(std::max(v, lo), hi): NaN stays NaN (and is out already)
    if constexpr ((Clamp & clamp_grid) != 0)
      v[d] = _mm512_min_pd(kc.clamp_hi[d], _mm512_max_pd(kc.clamp_lo[d], v[d]));
    outside = _mm512_ternarylogic_epi64(
        outside, _mm512_castpd_si512(_mm512_sub_pd(v[d], kc.next_lo[d])),
        _mm512_castpd_si512(_mm512_sub_pd(kc.next_hi[d], v[d])), 0xFE);  // (a | b | c)
    // the boundary-line method: between the lines with slack, then onto them
    if constexpr ((Clamp & clamp_lines) != 0)
      v[d] = _mm512_min_pd(kc.line_hi[d], _mm512_max_pd(kc.line_lo[d], v[d]));
  }
  const __mmask8 ok = static_cast<__mmask8>(live & ~nf & ~_mm512_movepi64_mask(outside));
  if (okv) {
    const __m512d one = _mm512_set1_pd(1.0);
    _mm512_mask_storeu_pd(okv + t, live, _mm512_maskz_mov_pd(ok, one));
    _mm512_mask_storeu_pd(nfv + t, live, _mm512_maskz_mov_pd(nf, one));
  }
  reach = _mm512_mask_sub_epi64(reach, ok, reach, _mm512_set1_epi64(-1));
  return ok;
}

/// One control for one block of 8 points (lanes `live`): admission (avx512_admit), cells,
/// corners, blend, and the update of the running minima `m`. The slot's rows are read as whole
/// vectors (they are L long): lanes past `live` are masked.
template <std::size_t N, bool Level, unsigned Clamp, std::size_t L>
DPEMS_AVX512_TARGET DPEMS_KERNEL_INLINE void avx512_block(
    const SimdAxes<N>& ax, const Avx512Consts<N>& kc, const double* __restrict slot, std::size_t t,
    __mmask8 live, const double* __restrict jn, const double* __restrict ln,
    const double* __restrict dj, const double* __restrict dl, __m512d tol, __m512d cv,
    Avx512Block& m, __m512i& reach, double* __restrict okv, double* __restrict nfv,
    SimdPathCounts& paths) noexcept {
  __m512d v[N], ct;
  const __mmask8 ok = avx512_admit<N, Clamp, L>(kc, slot, t, live, v, ct, reach, okv, nfv, paths);
  if (ok == 0) return;  // no point of the block reaches the next grid: nothing changes
  const __m512d zero = _mm512_setzero_pd();

  // cells and weights (those of masked points are never used: the window ignores them and
  // the gathers skip them)
  __m512i cell[N];
  __m512d w[N];
  for (std::size_t d = 0; d < N; ++d) {
    if (ax.points[d] != nullptr) {
      avx512_lookup(ax, kc, d, ok, v[d], cell[d], w[d]);
      continue;
    }
    // tt clamped to [0, max_cell + 1] first: then tt - cell is already in [0, 1] (the same
    // cell and weight as the portable pass, which clamps the weight instead)
    const __m512d tt = _mm512_min_pd(
        kc.cell_hi[d],
        _mm512_max_pd(zero, _mm512_mul_pd(_mm512_sub_pd(v[d], kc.lo[d]), kc.inv_step[d])));
    cell[d] = _mm512_cvttpd_epi64(_mm512_min_pd(kc.max_cell[d], tt));
    w[d] = _mm512_sub_pd(tt, _mm512_cvtepi64_pd(cell[d]));
  }
  // The window starts at the cell of the first reachable point; every reachable point must
  // lie at most 14 cells above it (unsigned compare: below it fails) and, with more states, in
  // its row of the other axes. One broadcast-permute per axis instead of horizontal reductions;
  // the tests look for lanes that fail (a mask compared with zero).
  const __m512i first = _mm512_set1_epi64(__builtin_ctz(static_cast<unsigned>(ok)));
  const __m512i f0 = _mm512_permutexvar_epi64(first, cell[0]);
  const __m512i rel = _mm512_maskz_sub_epi64(ok, cell[0], f0);
  // (another row: a cell that differs from the first point's in another axis, or-ed into the
  // offset above bit 3, so that one compare tests both)
  __m512i key = rel;
  const std::int64_t c0 = _mm_cvtsi128_si64(_mm512_castsi512_si128(f0));
  std::int64_t row = 0;
  for (std::size_t d = 1; d < N; ++d) {
    const __m512i fd = _mm512_permutexvar_epi64(first, cell[d]);
    key = _mm512_or_si512(key, _mm512_slli_epi64(_mm512_xor_si512(cell[d], fd), 4));
    row += _mm_cvtsi128_si64(_mm512_castsi512_si128(fd)) * ax.stride[d];
  }
  const bool fits = row + kc.span + c0 + 16 <= ax.table_size;  // (the window's loads)
  const __m512i rel1 = _mm512_add_epi64(rel, _mm512_set1_epi64(1));
  __m512i base = cell[0];
  __m512d j, l = zero;
  const std::int64_t start = row + c0;
  // (no lambda here: GCC does not compile a lambda for the enclosing function's target)
  // the eight points in eight consecutive cells (the common case): the corners are plain
  // unaligned loads, no permutes
  constexpr Avx512Path consecutive = Avx512Path::consecutive, win = Avx512Path::window,
                       gather = Avx512Path::gather;
  // (consecutive first, the common case: one compare; key is the lane's offset only where the
  // lane is in the first one's row)
  const __m512i iota = _mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0);
  if (fits && _mm512_mask_cmpneq_epi64_mask(ok, key, iota) == 0) {
    ++paths.window;
    ++paths.consecutive;
    j = avx512_interp<N, consecutive>(jn, dj, start, rel, rel1, ok, base, kc.row_start, w);
    if constexpr (Level)
      l = avx512_interp<N, consecutive>(ln, dl, start, rel, rel1, ok, base, kc.row_start, w);
  } else if (fits &&
             _mm512_mask_cmp_epu64_mask(ok, key, _mm512_set1_epi64(14), _MM_CMPINT_NLE) == 0) {
    ++paths.window;
    j = avx512_interp<N, win>(jn, dj, start, rel, rel1, ok, base, kc.row_start, w);
    if constexpr (Level)
      l = avx512_interp<N, win>(ln, dl, start, rel, rel1, ok, base, kc.row_start, w);
  } else {
    ++paths.gather;
    for (std::size_t d = 1; d < N; ++d)
      base = _mm512_add_epi64(base, _mm512_mullo_epi64(cell[d], _mm512_set1_epi64(ax.stride[d])));
    j = avx512_interp<N, gather>(jn, dj, start, rel, rel1, ok, base, kc.row_start, w);
    if constexpr (Level)
      l = avx512_interp<N, gather>(ln, dl, start, rel, rel1, ok, base, kc.row_start, w);
  }
  j = _mm512_add_pd(ct, j);
  // updates where a control is strictly better (the first minimum wins, as in the portable
  // pass); only reachable points (ok) take part
  if constexpr (Level) {
    avx512_level_update(m, ok, l, j, cv, tol);
  } else {
    (void)ln, (void)dl;
    (void)tol;
    avx512_update(m.bJ, m.aJ, ok, j, cv);
  }
}

/// Pass 2 over one segment of `len` points for a batch of `nb` controls. Control `b` of the
/// batch has index `controls[b]` and its model results in `batch + b * (N + 2) * L`: N rows of
/// next states, then the stage costs, then the feasibility flags (1.0 / 0.0), L apart (see the
/// engine's portable pass 2 for their meaning). The running minima stay in registers over the
/// batch. The per-point flags `okv` / `nfv` (of the batch's last control) are written only when
/// given (tests); their counts always.
template <std::size_t N, bool Level, unsigned Clamp, std::size_t L>
[[gnu::noinline]] DPEMS_AVX512_TARGET void pass2_avx512(
    const SimdAxes<N>& ax, const double* __restrict batch, const double* __restrict controls,
    std::size_t nb, std::size_t len, const double* __restrict jn, const double* __restrict ln,
    const double* __restrict dj, const double* __restrict dl, double ltol, const SimdMinima& mins,
    double* __restrict okv, double* __restrict nfv, SimdPathCounts& paths) noexcept {
  static_assert(N >= 1 && N <= 4, "pass2_avx512: one to four states");
  static_assert(L % 8 == 0, "pass2_avx512: segments are whole vectors");
  const __m512d tol = _mm512_set1_pd(ltol);
  SimdPathCounts counts;  // a local: stores through `paths` would alias the tables for GCC
  const Avx512Consts<N> kc(ax);
  __m512i reach = _mm512_setzero_si512();
  for (std::size_t t = 0; t < len; t += 8) {
    const __mmask8 live = avx512_live(len, t);
    Avx512Block m = avx512_load_block<Level>(mins, t);
    for (std::size_t b = 0; b < nb; ++b)
      avx512_block<N, Level, Clamp, L>(ax, kc, batch + b * (N + 2) * L, t, live, jn, ln, dj, dl,
                                       tol, _mm512_set1_pd(controls[b]), m, reach, okv, nfv,
                                       counts);
    avx512_store_block<Level>(mins, t, m);
  }
  avx512_add_counts(paths, counts, reach);
  avx512_leave();
}

}  // namespace dpems::detail

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif
