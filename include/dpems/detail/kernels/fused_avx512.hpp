#pragma once
/// \file detail/kernels/fused_avx512.hpp
/// The AVX-512 kernel with a point-split model's pass fused in (see the function comment).

#include <cstddef>

#include "dpems/concepts.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/detail/kernels/avx512.hpp"
#include "dpems/detail/kernels/simd_common.hpp"

namespace dpems::detail {

#if defined(DPEMS_HAVE_AVX512_PASS2)
/// Passes 1 and 2 fused per block of 8 points on AVX-512 (one to four states), for point-split
/// models and vector steps: for each block, the model for every control of the batch
/// (`block.run<8>`: PointSplitBlock, a loop of 8 points the compiler vectorises, or
/// VectorStepBlock, one call of the model's template with `simd::batch<8>`), its results in a small
/// local array, then pass 2 of the block over the batch with the running minima in registers. The
/// model's code is inlined here and so compiled for AVX-512 in any build, and its square roots (the
/// divider unit) run beside pass 2's compares and blends instead of before them.
///
/// The block reads L entries of its axis-0 values and bounds flags: those past `len` are read,
/// and their flags must be 0 (then no control is feasible there, and the kernel needs no mask
/// of the live lanes); `controls[b]` is the index of the batch's control b. Non-finite model
/// results are only counted: the caller reruns the model to find them.
template <std::size_t N, bool Level, unsigned Clamp, class Block>
[[gnu::noinline]] DPEMS_AVX512_TARGET void fused_avx512(
    const SimdAxes<N>& ax, const Block& block, const double* __restrict controls, std::size_t nb,
    std::size_t len, const double* __restrict jn, const double* __restrict ln,
    const double* __restrict dj, const double* __restrict dl, double ltol, const SimdMinima& mins,
    SimdPathCounts& paths) {
  static_assert(N >= 1 && N <= 4, "fused_avx512: one to four states");
  constexpr std::size_t B = 8;
  const __m512d tol = _mm512_set1_pd(ltol);
  const Avx512Consts<N> kc(ax);
  __m512i reach = _mm512_setzero_si512();
  SimdPathCounts counts;
  for (std::size_t t = 0; t < len; t += B) {
    // every lane live: the block's feasibility flags are 0 past len (the caller's bounds
    // flags are), so those lanes are never admitted (fewer mask operations per control)
    constexpr __mmask8 live = 0xFF;
    Avx512Block blk = avx512_load_block<Level>(mins, t);
    // the model for the block and every control of the batch first, so that its chains
    // (the square root) do not hold up the table loads of pass 2
    alignas(64) double out[fused_batch][(N + 2) * B];
    block.template run<B>(t, nb, out);
    for (std::size_t b = 0; b < nb; ++b)
      avx512_block<N, Level, Clamp, B>(ax, kc, out[b], 0, live, jn, ln, dj, dl, tol,
                                       _mm512_set1_pd(controls[b]), blk, reach, nullptr, nullptr,
                                       counts);
    avx512_store_block<Level>(mins, t, blk);
  }
  avx512_add_counts(paths, counts, reach);
  avx512_leave();
}
#endif

}  // namespace dpems::detail
