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
/// Passes 1 and 2 fused per block of 8 points, for point-split models on AVX-512 (one to four
/// states on uniform grids): for each block, the model for every control of the batch (a loop
/// of 8 points the compiler vectorises, its results in registers and a small local array), then
/// pass 2 of the block over the batch with the running minima in registers. The model's code is
/// inlined here and so compiled for AVX-512 in any build, and its square roots (the divider
/// unit) run beside pass 2's compares and blends instead of before them.
///
/// `x0` and `inb` have L entries (those past `len` are read, and masked); `preps[b]` is the
/// prepared part of control `controls[b]`. Non-finite model results are only counted: the
/// caller reruns pass 1 to find them.
template <std::size_t N, bool Level, unsigned Clamp, class M, class D, class P>
[[gnu::noinline]] DPEMS_AVX512_TARGET void fused_avx512(
    const SimdAxes<N>& ax, const M& m, const double* __restrict x0, const State<N> x,
    const PointStore<D, segment_length>& store, const P* const* __restrict preps,
    const double* __restrict controls, std::size_t nb, const Stage st, std::size_t len,
    const double* __restrict inb, const double* __restrict jn, const double* __restrict ln,
    double ltol, const SimdMinima& mins, SimdPathCounts& paths) {
  static_assert(N >= 1 && N <= 4, "fused_avx512: one to four states");
  constexpr std::size_t B = 8;
  const __m512d tol = _mm512_set1_pd(ltol);
  const Avx512Consts<N> kc(ax);
  __m512i reach = _mm512_setzero_si512();
  SimdPathCounts counts;
  for (std::size_t t = 0; t < len; t += B) {
    const __mmask8 live = avx512_live(len, t);
    Avx512Block blk = avx512_load_block<Level>(mins, t);
    // the model for the block and every control of the batch first, so that its chains
    // (the square root) do not hold up the table loads of pass 2
    alignas(64) double out[control_batch][(N + 2) * B];
    model_block<N, B>(m, x0, x, store, preps, nb, st, t, inb, out);
    for (std::size_t b = 0; b < nb; ++b)
      avx512_block<N, Level, Clamp, B>(ax, kc, out[b], 0, live, jn, ln, tol,
                                       _mm512_set1_pd(controls[b]), blk, reach, nullptr, nullptr,
                                       counts);
    avx512_store_block<Level>(mins, t, blk);
  }
  avx512_add_counts(paths, counts, reach);
  avx512_leave();
}
#endif

}  // namespace dpems::detail
