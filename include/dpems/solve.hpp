#pragma once
/// \file solve.hpp
/// The algorithms: `estimate_memory`, `backward` (the DP recursion), `forward` (simulation of the
/// optimal trajectory from any x0, reusing one backward pass), `solve` (both) and `simulate`
/// (apply a given control sequence).

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#if defined(__unix__) || defined(__APPLE__)
#include <unistd.h>
#endif

#include "dpems/concepts.hpp"
#include "dpems/detail/pass2_avx512.hpp"
#include "dpems/detail/thread_pool.hpp"
#include "dpems/error.hpp"
#include "dpems/grid.hpp"
#include "dpems/interpolation.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"
#include "dpems/solution.hpp"

namespace dpems {

/// The backward-pass result type of model M.
template <class M>
using BackwardOf = BackwardResult<M::state_dim, M::control_dim>;
/// The solution type of model M.
template <class M>
using SolutionOf = Solution<M::state_dim, M::control_dim>;

namespace detail {

/// Level-set values at or below this count as "target reachable": `fraction` of the smallest
/// grid cell, in the normalised units of the level-set function (state / grid span).
template <std::size_t N>
double level_tolerance(const Grid<N>& g, double fraction) noexcept {
  double cell = 1.0;
  for (std::size_t i = 0; i < N; ++i) {
    const Axis& a = g.axis(i);
    double smallest = a.hi() - a.lo();
    for (std::size_t j = 1; j < a.size(); ++j) smallest = std::min(smallest, a[j] - a[j - 1]);
    cell = std::min(cell, smallest / (a.hi() - a.lo()));
  }
  return fraction * cell;
}

/// Physical memory in bytes (0 when unknown).
inline std::size_t physical_memory_bytes() noexcept {
#if defined(_SC_PHYS_PAGES) && defined(_SC_PAGE_SIZE)
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page = sysconf(_SC_PAGE_SIZE);
  if (pages > 0 && page > 0)
    return static_cast<std::size_t>(pages) * static_cast<std::size_t>(page);
#endif
  return 0;
}

/// a*b, or an InvalidInput when it overflows std::size_t.
inline std::size_t checked_mul(std::size_t a, std::size_t b, const char* what) {
  if (a != 0 && b > std::numeric_limits<std::size_t>::max() / a)
    fail_input("memory estimate", std::string("a ") + what + " that fits in 64 bits",
               std::string("an overflow (") + std::to_string(a) + " x " + std::to_string(b) + ")",
               "reduce the number of grid points, controls or stages");
  return a * b;
}

/// Level-set function of the final-state target: max_i max(lo_i - x_i, x_i - hi_i) / span_i,
/// with the target intersected with the grid box (<= 0 inside the target).
template <std::size_t N>
double target_level(const State<N>& x, const Box<N>& target, const Grid<N>& g) noexcept {
  double l = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < N; ++i) {
    const double glo = g.axis(i).lo(), ghi = g.axis(i).hi();
    const double lo = std::max(target.lo[i], glo), hi = std::min(target.hi[i], ghi);
    const double span = ghi - glo;
    l = std::max(l, std::max(lo - x[i], x[i] - hi) / span);
  }
  return l;
}

/// Half-width of the tolerance band around bounds, per axis (rounding in the model's arithmetic
/// must not turn a next state exactly on the boundary into an infeasible arc).
template <std::size_t N>
State<N> bound_slack(const Grid<N>& g) noexcept {
  State<N> e{};
  for (std::size_t i = 0; i < N; ++i) e[i] = 1e-12 * (g.axis(i).hi() - g.axis(i).lo());
  return e;
}

template <std::size_t N>
bool inside(const State<N>& x, const Box<N>& b, const State<N>& slack) noexcept {
  for (std::size_t i = 0; i < N; ++i)
    if (!(x[i] >= b.lo[i] - slack[i] && x[i] <= b.hi[i] + slack[i])) return false;
  return true;
}

/// Stage-independent data of a control: the model's `Prepared` for split models, nothing else.
template <class M, bool Split>
struct PreparedOf {
  struct None {};
  using type = None;
};
template <class M>
struct PreparedOf<M, true> {
  using type = typename M::Prepared;
};

template <std::size_t N>
std::string state_str(const State<N>& x) {
  return vec_str(x.data(), N);
}

/// `m.step_prepared(x, prep, s)`, named only when Enable (so non-split models compile).
template <bool Enable, class M, class P>
StepResult<M::state_dim> split_step(const M& m, const State<M::state_dim>& x, const P& prep,
                                    const Stage& s) {
  if constexpr (Enable) {
    return m.step_prepared(x, prep, s);
  } else {
    (void)m, (void)x, (void)prep, (void)s;
    return {};
  }
}

/// Point data of a model with per-point data (nothing otherwise).
template <class M>
struct PointDataOf {
  struct None {};
  using type = None;
};
template <class M>
requires PointSplitModel<M>
struct PointDataOf<M> {
  using type = typename M::PointData;
};

template <class M>
typename PointDataOf<M>::type point_data_of(const M& m, const State<M::state_dim>& x,
                                            const Stage& s) {
  if constexpr (StageFreePointData<M>) {
    (void)s;
    return m.point_data(x);
  } else if constexpr (PointSplitModel<M>) {
    return m.point_data(x, s);
  } else {
    (void)m, (void)x, (void)s;
    return {};
  }
}

/// `m.step_point(x, pd, prep, s)`, named only when Enable.
template <bool Enable, class M, class D, class P>
StepResult<M::state_dim> point_step(const M& m, const State<M::state_dim>& x, const D& pd,
                                    const P& prep, const Stage& s) {
  if constexpr (Enable && PointSplitModel<M>) {
    return m.step_point(x, pd, prep, s);
  } else {
    (void)m, (void)x, (void)pd, (void)prep, (void)s;
    return {};
  }
}

/// Points per task of the backward pass (a segment of the contiguous axis).
inline constexpr std::size_t segment_length = 256;
/// Controls per batch of the AVX-512 kernel (its running minima stay in registers over a batch).
inline constexpr std::size_t control_batch = 8;

/// Per-point data of a segment. Stored as structure of arrays (word f of point t at w[f][t])
/// when the type is trivially copyable and made of whole 8-byte words: pass 1 then rebuilds
/// each point's data from contiguous loads, where an array of structs would cost the
/// vectorised loop a transpose (three permutes per word and vector on AVX-512).
template <class D, std::size_t L>
struct PointStore {
  static constexpr bool soa =
      std::is_trivially_copyable_v<D> && sizeof(D) % 8 == 0 && sizeof(D) <= std::size_t{32} * 8;
  static constexpr std::size_t words = soa ? sizeof(D) / 8 : 1;
  alignas(64) std::uint64_t w[words][L];  // soa
  D aos[soa ? 1 : L];                     // otherwise

  void set(std::size_t t, const D& d) noexcept {
    if constexpr (soa) {
      std::uint64_t tmp[words];
      std::memcpy(tmp, &d, sizeof(D));
      for (std::size_t f = 0; f < words; ++f) w[f][t] = tmp[f];
    } else {
      aos[t] = d;
    }
  }
};

/// Point t of a point store's words (see PointStore).
template <class D, std::size_t L>
inline D point_from_words(const std::uint64_t* __restrict w, std::size_t t) noexcept {
  constexpr std::size_t F = sizeof(D) / 8;
  std::uint64_t tmp[F];
  for (std::size_t f = 0; f < F; ++f) tmp[f] = w[f * L + t];
  D d;
  std::memcpy(&d, tmp, sizeof(D));
  return d;
}

/// The model at point t of a segment, with the point's data from the store.
template <class M, class D, class P>
inline StepResult<M::state_dim> step_at(const M& m, const State<M::state_dim>& x,
                                        const PointStore<D, segment_length>& store, std::size_t t,
                                        const P& prep, const Stage& st) noexcept {
  if constexpr (PointStore<D, segment_length>::soa)
    return m.step_point(x, point_from_words<D, segment_length>(&store.w[0][0], t), prep, st);
  else
    return m.step_point(x, store.aos[t], prep, st);
}

/// Pass 1 of the backward kernel for point-split models: the model at every point of a segment.
/// A separate, never-inlined function so that `__restrict` tells the compiler that the outputs
/// alias neither the model nor its inputs (GCC drops that knowledge when it inlines), which lets
/// it hoist the model's constants and vectorise the loop. One call per (segment, control).
template <class M, class D, class P>
[[gnu::noinline]] void pass1_point(const M& m, const double* __restrict x0, State<M::state_dim> x,
                                   const PointStore<D, segment_length>& store, const P prep,
                                   const Stage st, std::size_t len, double* __restrict nx,
                                   double* __restrict cost, double* __restrict feas,
                                   const double* __restrict inb) {
  constexpr std::size_t N = M::state_dim;
  constexpr std::size_t L = segment_length;
  for (std::size_t t = 0; t < len; ++t) {
    State<N> xt = x;  // a fresh local per point (a store into a reused array blocks SRA)
    xt[0] = x0[t];
    const StepResult<N> res = step_at(m, xt, store, t, prep, st);
    [&]<std::size_t... I>(std::index_sequence<I...>) { ((nx[I * L + t] = res.next[I]), ...); }
    (std::make_index_sequence<N>{});
    cost[t] = res.cost;
    feas[t] = (res.feasible & (inb[t] != 0.0)) ? 1.0 : 0.0;
  }
}

#if defined(DPEMS_HAVE_AVX512_PASS2)
/// Passes 1 and 2 fused per block of 8 points, for point-split models on AVX-512 (one- and
/// two-state uniform grids): for each block, the model for every control of the batch (a loop
/// of 8 points the compiler vectorises, its results in registers and a small local array), then
/// pass 2 of the block over the batch with the running minima in registers. The model's code is
/// inlined here and so compiled for AVX-512 in any build, and its square roots (the divider
/// unit) run beside pass 2's compares and blends instead of before them.
///
/// `x0` and `inb` have L entries (those past `len` are read, and masked); `preps[b]` is the
/// prepared part of control `controls[b]`. Non-finite model results are only counted: the
/// caller reruns pass 1 to find them.
template <std::size_t N, bool Level, bool Clamp, class M, class D, class P>
[[gnu::noinline]] DPEMS_AVX512_TARGET void fused_avx512(
    const Avx512Axes<N>& ax, const M& m, const double* __restrict x0, const State<N> x,
    const PointStore<D, segment_length>& store, const P* const* __restrict preps,
    const double* __restrict controls, std::size_t nb, const Stage st, std::size_t len,
    const double* __restrict inb, const double* __restrict jn, const double* __restrict ln,
    double ltol, const Avx512Minima& mins, Avx512PathCounts& paths) noexcept {
  static_assert(N == 1 || N == 2, "fused_avx512: one or two states");
  constexpr std::size_t B = 8;
  const __m512d tol = _mm512_set1_pd(ltol);
  const Avx512Consts<N> kc(ax);
  __m512i reach = _mm512_setzero_si512();
  Avx512PathCounts counts;
  for (std::size_t t = 0; t < len; t += B) {
    const __mmask8 live = avx512_live(len, t);
    Avx512Block blk = avx512_load_block<Level>(mins, t);
    // the model for the block and every control of the batch first, so that its chains
    // (the square root) do not hold up the table loads of pass 2
    alignas(64) double out[control_batch][(N + 2) * B];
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
    for (std::size_t b = 0; b < nb; ++b)
      avx512_block<N, Level, Clamp, B>(ax, kc, out[b], 0, live, jn, ln, tol,
                                       _mm512_set1_pd(controls[b]), blk, reach, nullptr, nullptr,
                                       counts);
    avx512_store_block<Level>(mins, t, blk);
  }
  avx512_add_counts(paths, counts, reach);
}
#endif

/// Per-axis constants of a grid for the hot loop: O(1) cell lookup on uniform axes without
/// touching the breakpoint vectors.
template <std::size_t N>
struct FastGrid {
  std::array<double, N> lo{}, inv_step{}, max_cell{};
  std::array<std::size_t, N> stride{};
  std::array<bool, N> uniform{};
  const Grid<N>* grid;

  explicit FastGrid(const Grid<N>& g) : grid(&g) {
    for (std::size_t i = 0; i < N; ++i) {
      lo[i] = g.axis(i).lo();
      inv_step[i] = g.axis(i).inv_step();
      max_cell[i] = static_cast<double>(g.axis(i).size() - 2);
      stride[i] = g.stride(i);
      uniform[i] = g.axis(i).is_uniform();
    }
  }
  /// Stencil of a point inside the grid (weights clamped to [0, 1]).
  Stencil<N> stencil(const State<N>& x) const noexcept {
    Stencil<N> s;
    for (std::size_t i = 0; i < N; ++i) {
      double w;
      std::size_t idx;
      if (uniform[i]) {
        const double t = (x[i] - lo[i]) * inv_step[i];
        const double fl = std::min(std::max(std::floor(t), 0.0), max_cell[i]);
        idx = static_cast<std::size_t>(fl);
        w = t - fl;
      } else {
        const Axis::Cell c = grid->axis(i).locate(x[i]);
        idx = c.index;
        w = c.weight;
      }
      s.base += idx * stride[i];
      s.weight[i] = std::min(std::max(w, 0.0), 1.0);
    }
    return s;
  }
  double blend(const double* table, const Stencil<N>& s) const noexcept {
    if constexpr (N == 1) {
      const double* t = table + s.base;
      return t[0] + s.weight[0] * (t[1] - t[0]);
    } else if constexpr (N == 2) {
      const double* t0 = table + s.base;
      const double* t1 = t0 + stride[1];
      const double a = t0[0] + s.weight[0] * (t0[1] - t0[0]);
      const double b = t1[0] + s.weight[0] * (t1[1] - t1[0]);
      return a + s.weight[1] * (b - a);
    } else {
      return dpems::blend(*grid, table, s);
    }
  }
};

/// Multilinear blend with 32-bit offsets (the form GCC turns into gathers).
template <std::size_t N>
inline double blend32(const double* __restrict tb, std::uint32_t base,
                      const std::array<double, N>& wt,
                      const std::array<std::uint32_t, N>& stride) noexcept {
  if constexpr (N == 1) {
    const double a = tb[base], b = tb[base + 1U];
    (void)stride;
    return a + wt[0] * (b - a);
  } else if constexpr (N == 2) {
    const std::uint32_t o1 = base + stride[1];
    const double a0 = tb[base], a1 = tb[base + 1U], b0 = tb[o1], b1 = tb[o1 + 1U];
    const double a = a0 + wt[0] * (a1 - a0);
    const double b = b0 + wt[0] * (b1 - b0);
    return a + wt[1] * (b - a);
  } else {
    double sum = 0.0;
    for (std::uint32_t corner = 0; corner < (1U << N); ++corner) {
      double w = 1.0;
      std::uint32_t off = base;
      for (std::size_t d = 0; d < N; ++d) {
        const bool up = (corner >> d) & 1U;
        w *= up ? wt[d] : 1.0 - wt[d];
        off += up ? stride[d] : 0U;
      }
      sum += w * tb[off];
    }
    return sum;
  }
}

/// Pass 2 of the backward kernel for one control over a segment: bounds check, multilinear
/// interpolation of the next stage's cost-to-go (and level set), running minimum. Written
/// without branches on the data (invalid points are masked with selects, their indices kept in
/// range) so that GCC can vectorise it; never inlined so that `__restrict` holds.
template <std::size_t N, bool Level, bool Uniform>
[[gnu::noinline]] void pass2(const FastGrid<N>& fg, const State<N> nlo, const State<N> nhi,
                             bool clamp, const double* __restrict nx, const double* __restrict cost,
                             const double* __restrict feas, std::size_t len,
                             const double* __restrict jn, const double* __restrict ln, double ltol,
                             double c, double* __restrict bJ, double* __restrict aJ,
                             double* __restrict bJt, double* __restrict aJt, double* __restrict bL,
                             double* __restrict aL, double* __restrict jL, double* __restrict okv,
                             double* __restrict nfv) {
  // (the outputs are parameters: GCC ignores __restrict on local pointers)
  constexpr std::size_t L = segment_length;
  constexpr double inf = std::numeric_limits<double>::infinity();
  std::array<double, N> lo, inv, maxc, glo, ghi;
  std::array<std::uint32_t, N> stride;
  for (std::size_t d = 0; d < N; ++d) {
    lo[d] = fg.lo[d];
    inv[d] = fg.inv_step[d];
    maxc[d] = fg.max_cell[d];
    stride[d] = static_cast<std::uint32_t>(fg.stride[d]);
    // clamping to +-inf is a no-op (and NaN stays NaN): no data-independent select in the loop
    glo[d] = clamp ? fg.grid->axis(d).lo() : -inf;
    ghi[d] = clamp ? fg.grid->axis(d).hi() : inf;
  }
  for (std::size_t t = 0; t < len; ++t) {
    // all flags are doubles or 64-bit compare masks: mixing them with byte masks needs mask
    // conversions that GCC 12 does not vectorise
    const bool f = feas[t] != 0.0;
    const double ct = cost[t];
    bool ok = f & std::isfinite(ct);
    bool nonfin = f & !std::isfinite(ct);
    std::uint32_t base = 0;  // 32-bit offsets: grids have < 2^32 points (checked)
    std::array<double, N> wt;
    // one axis; unrolled over the axes with a fold (GCC leaves a loop nest unvectorised)
    const auto axis = [&](auto dc) {
      constexpr std::size_t d = decltype(dc)::value;
      double v = nx[d * L + t];
      nonfin |= f & !std::isfinite(v);
      v = std::min(std::max(v, glo[d]), ghi[d]);
      // NaN fails both comparisons, so a NaN next state is never valid
      ok &= (v >= nlo[d]);
      ok &= (v <= nhi[d]);
      v = ok ? v : lo[d];  // keep indices in range for masked points
      std::uint32_t idx;
      double w;
      if constexpr (Uniform) {
        // truncation of a non-negative value is floor (and vectorises without SSE4.1)
        const double tt = (v - lo[d]) * inv[d];
        const double tc = std::min(std::max(tt, 0.0), maxc[d]);
        const auto ii = static_cast<std::int32_t>(tc);
        idx = static_cast<std::uint32_t>(ii);
        w = tt - static_cast<double>(ii);
      } else {
        const Axis::Cell cell = fg.grid->axis(d).locate(v);
        idx = static_cast<std::uint32_t>(cell.index);
        w = cell.weight;
      }
      base += idx * stride[d];
      wt[d] = std::min(std::max(w, 0.0), 1.0);
    };
    [&]<std::size_t... D>(std::index_sequence<D...>) {
      (axis(std::integral_constant<std::size_t, D>{}), ...);
    }
    (std::make_index_sequence<N>{});
    okv[t] = ok ? 1.0 : 0.0;
    nfv[t] = nonfin ? 1.0 : 0.0;
    // Unconditional loads (masked points read the grid's first cell) and the mask applied as
    // `+ inf`: a select would let GCC sink the loads into a branch and stop vectorising. The
    // tables are finite, so a masked value is exactly +inf.
    const double mask = ok ? 0.0 : inf;
    const double j = (ct + blend32<N>(jn, base, wt, stride)) + mask;
    // Running minima as min(), argmin updates as arithmetic on doubles (control indices are
    // exact in a double): a select on a stored value becomes a conditional store in GCC, and
    // 32-bit index lanes next to 64-bit compare masks need conversions it cannot vectorise.
    const auto pick = [c](double old, bool take) { return old + (take ? 1.0 : 0.0) * (c - old); };
    if constexpr (Level) {
      const double l = blend32<N>(ln, base, wt, stride) + mask;
      const double j0 = j + (l <= 0.0 ? 0.0 : inf);
      const double j1 = j + (l <= ltol ? 0.0 : inf);
      const double o0 = bJ[t], o1 = bJt[t], oL = bL[t];
      aJ[t] = pick(aJ[t], j0 < o0);
      bJ[t] = std::min(o0, j0);
      aJt[t] = pick(aJt[t], j1 < o1);
      bJt[t] = std::min(o1, j1);
      const bool lower = l < oL;
      aL[t] = pick(aL[t], lower);
      bL[t] = std::min(oL, l);
      jL[t] = lower ? j : jL[t];
    } else {
      (void)ln;
      (void)ltol;
      const double o = bJ[t];
      aJ[t] = pick(aJ[t], j < o);
      bJ[t] = std::min(o, j);
    }
  }
}

/// Pass 2 for the boundary-line method (one state, scalar): next states must land between the
/// next stage's lines; interpolation next to a line uses the line's exact cost.
inline void boundary_pass2(const Axis& ax, const BoundaryStage& bl, double nlo, double nhi,
                           double slack, const double* nx, const double* cost, const double* feas,
                           std::size_t len, const double* jn, double c, double* bJ, double* aJ,
                           double* okv, double* nfv) {
  for (std::size_t t = 0; t < len; ++t) {
    const double v = nx[t];
    const bool f = feas[t] != 0.0;
    nfv[t] = (f && !(std::isfinite(v) && std::isfinite(cost[t]))) ? 1.0 : 0.0;
    const bool ok = f && nfv[t] == 0.0 && !bl.empty && v >= nlo && v <= nhi && v >= bl.lo - slack &&
                    v <= bl.hi + slack;
    okv[t] = ok ? 1.0 : 0.0;
    if (!ok) continue;
    const double j = cost[t] + boundary_interp(ax, jn, bl, std::min(std::max(v, bl.lo), bl.hi));
    if (j < bJ[t]) {
      bJ[t] = j;
      aJ[t] = c;
    }
  }
}

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// Threads the backward pass uses for a problem of this size.
inline unsigned threads_for(const Options& opt, std::size_t points, std::size_t controls) {
  if (opt.threads != 0) return opt.threads;  // an explicit request is honoured
  // Each stage costs one fork/join, which small stages do not repay: with all threads by
  // default, stages of fewer than 5*10^4 evaluations run on one (measured: study A at
  // 1001 x 21 gained at most 10 % from a second thread; docs/performance.md).
  if (points * controls < 50000) return 1;
  return hardware_threads();
}

}  // namespace detail

namespace detail {
/// The memory limit of a solve: Options::memory_limit_bytes, or 3/4 of the physical memory (0:
/// unknown, no limit).
inline std::size_t memory_limit(const Options& opt) {
  if (opt.memory_limit_bytes) return opt.memory_limit_bytes;
  const std::size_t phys = physical_memory_bytes();
  return phys ? phys / 4 * 3 : std::size_t{0};
}

/// Stages (of 0..K) whose cost-to-go tables a backward pass with `opt` keeps: all, or the tail.
inline std::size_t kept_stages(const Options& opt, std::size_t K) noexcept {
  if (opt.keep_cost_to_go || opt.forward == ForwardMode::value) return K + 1;
  return std::min(opt.keep_last_stages, K + 1);
}

/// Whether the backward pass keeps every grid point's point data for the whole solve (stage-free
/// point data, evaluated through the point split).
template <class M>
bool caches_point_data(const Options& opt) noexcept {
  return StageFreePointData<M> && opt.use_split;
}

/// Segments (tasks) of the backward pass over a grid: rows of the contiguous axis, cut into
/// segment_length points.
template <std::size_t N>
std::size_t segments_of(const Grid<N>& g) noexcept {
  const std::size_t n0 = g.extent(0);
  return (g.size() / n0) * ((n0 + segment_length - 1) / segment_length);
}
}  // namespace detail

/// Bytes a solve of `p` with `opt` will allocate, estimated before allocating anything.
template <class M>
MemoryEstimate estimate_memory(const Problem<M>& p, const Options& opt = {}) {
  using detail::checked_mul;
  const std::size_t P = p.states.size(), C = p.controls.size(), K = p.stages();
  const bool level = opt.final_state == FinalStateMethod::level_set;
  const std::size_t table = checked_mul(P, sizeof(double) * (level ? 2 : 1), "cost table");
  MemoryEstimate e;
  e.control_maps =
      checked_mul(checked_mul(K, P, "control map"), detail::IndexMap::width_for(C), "control map");
  e.reachability = checked_mul(K + 1, (P + 7) / 8, "reachability map");
  // current + next stage, plus the stage-0 copy in the result
  e.cost_tables = checked_mul(3, table, "cost table");
  e.cost_tables += checked_mul(detail::kept_stages(opt, K), table, "kept cost-to-go tables");
  constexpr bool split = SplitModel<M>;
  std::size_t prep = sizeof(Control<M::control_dim>) + 1;
  if constexpr (split) prep += sizeof(typename M::Prepared);
  const unsigned threads = detail::threads_for(opt, P, C);
  // per thread: one segment's minima, flags and point data, and a batch of pass 1 results
  constexpr std::size_t N = M::state_dim;
#if defined(DPEMS_HAVE_AVX512_PASS2)
  constexpr std::size_t batch = detail::control_batch * (N + 2);
#else
  constexpr std::size_t batch = 0;
#endif
  const std::size_t scratch =
      detail::segment_length *
      ((16 + N + batch) * sizeof(double) + sizeof(typename detail::PointDataOf<M>::type));
  e.other = checked_mul(C, prep, "prepared controls") + threads * scratch;
  if (detail::caches_point_data<M>(opt))
    e.other += checked_mul(
        detail::segments_of(p.states),
        sizeof(detail::PointStore<typename detail::PointDataOf<M>::type, detail::segment_length>),
        "point data");
  return e;
}

/// The DP recursion: cost-to-go and control map of every stage, from N-1 down to 0.
/// Throws InvalidInput for a malformed problem, RuntimeFailure when the model returns a
/// non-finite result for a feasible point or the memory estimate exceeds the limit, and
/// Cancelled when `opt.cancel` is set.
template <class M>
BackwardOf<M> backward(const Problem<M>& p, const Options& opt = {}) {
  constexpr std::size_t N = M::state_dim;
  constexpr std::size_t Mc = M::control_dim;
  constexpr bool split = SplitModel<M>;
  using Prepared = typename detail::PreparedOf<M, split>::type;
  using PointData = typename detail::PointDataOf<M>::type;
  const auto t0 = std::chrono::steady_clock::now();

  p.validate();
  opt.validate();
  const std::size_t P = p.states.size(), C = p.controls.size(), K = p.stages();
  if (P >= std::numeric_limits<std::uint32_t>::max())
    detail::fail_input("Problem::states", "fewer than 2^32 grid points", std::to_string(P),
                       "use fewer state points (a table of this grid would need " +
                           std::to_string(P / (std::size_t{1} << 27)) + " GiB)");
  if (C > std::numeric_limits<std::uint32_t>::max())
    detail::fail_input("Problem::controls", "at most 2^32 - 1 controls", std::to_string(C),
                       "use fewer control points");
  const MemoryEstimate mem = estimate_memory(p, opt);
  const std::size_t limit = detail::memory_limit(opt);
  if (limit && mem.total() > limit)
    throw RuntimeFailure(detail::message(
        "backward",
        std::string("an estimated peak memory within the limit of ") + std::to_string(limit) +
            " bytes",
        std::to_string(mem.total()) + " bytes (control maps " + std::to_string(mem.control_maps) +
            ", cost tables " + std::to_string(mem.cost_tables) + ")",
        "use fewer state points, controls or stages, do not keep every cost-to-go table "
        "(keep_cost_to_go = false, forward = policy), or raise Options::memory_limit_bytes"));

  const bool level = opt.final_state == FinalStateMethod::level_set;
  const bool bline = opt.final_state == FinalStateMethod::boundary_line;
  if (bline && N != 1)
    detail::fail_input("Options::final_state", "boundary_line only for one-state problems",
                       std::to_string(N) + " states",
                       "use FinalStateMethod::level_set, which works for any number of states");
  const bool clamp = opt.out_of_grid == OutOfGrid::clamp;
  const double inf_cost = opt.infeasible_cost;
  const Grid<N>& g = p.states;
  const double ltol = detail::level_tolerance(g, opt.level_set_tolerance);
  const State<N> slack = detail::bound_slack(g);

  BackwardOf<M> r;
  r.states = g;
  r.controls = p.controls;
  r.stages = K;
  r.method = opt.final_state;
  r.infeasible_cost = inf_cost;
  r.level_tolerance = ltol;
  r.control_map = detail::IndexMap(K, P, C);
  r.reachable.assign(K + 1, {});
  r.diagnostics.memory = mem;
  r.diagnostics.reachable_share.assign(K + 1, 0.0);
  r.diagnostics.reachable_lo.assign(K + 1, 0.0);
  r.diagnostics.reachable_hi.assign(K + 1, 0.0);
  // tables of stages first_kept..K are kept (all, the last keep_last_stages, or none)
  const std::size_t first_kept = K + 1 - detail::kept_stages(opt, K);
  if (first_kept <= K) {
    r.cost.assign(K + 1, {});
    if (level) r.level.assign(K + 1, {});
  }

  std::vector<Control<Mc>> cvals(C);
  for (std::size_t c = 0; c < C; ++c) cvals[c] = p.controls.control(c);

  // Stage N: terminal cost and target.
  std::vector<double> Jn(P), Ln(level ? P : 0), Jc(P), Lc(level ? P : 0);
  if (bline) {
    // the lines at N: the target within the final bounds, with the terminal cost
    detail::BoundaryStage b;
    const Box<N> bN = p.bounds_at(K);
    b.lo = std::max(bN.lo[0], p.target.lo[0]);
    b.hi = std::min(bN.hi[0], p.target.hi[0]);
    b.empty = !(b.lo <= b.hi);
    if constexpr (HasTerminalCost<M> && N == 1) {
      b.cost_lo = static_cast<double>(p.model.terminal_cost({b.lo}));
      b.cost_hi = static_cast<double>(p.model.terminal_cost({b.hi}));
    }
    r.boundary.assign(K + 1, {});
    r.boundary[K] = b;
  }
  {
    const Box<N> bN = p.bounds_at(K);
    for (std::size_t q = 0; q < P; ++q) {
      const State<N> x = g.point(q);
      double tc = 0.0;
      if constexpr (HasTerminalCost<M>) tc = static_cast<double>(p.model.terminal_cost(x));
      if (!std::isfinite(tc))
        throw RuntimeFailure(detail::message("terminal_cost", "a finite terminal cost",
                                             detail::num(tc) + " at state " + detail::state_str(x),
                                             "return a finite value everywhere on the grid"));
      const bool in_bounds = detail::inside(x, bN, slack);
      if (level) {
        Jn[q] = in_bounds ? tc : inf_cost;
        Ln[q] = in_bounds ? detail::target_level(x, p.target, g) : inf_cost;
      } else {
        Jn[q] = (in_bounds && p.target.contains(x)) ? std::min(tc, inf_cost) : inf_cost;
      }
    }
  }
  auto record_stage = [&](std::size_t k, const std::vector<double>& J,
                          const std::vector<double>& L) {
    std::vector<bool>& reach = r.reachable[k];
    reach.assign(P, false);
    // one pass (this runs on one thread between the stages): the count, and the reachable
    // region projected on axis 0 as the lowest and highest index of axis 0 (the reachable
    // interval of a one-state problem)
    const std::size_t n0 = g.extent(0);
    std::size_t n = 0, ilo = n0, ihi = 0;
    for (std::size_t q0 = 0; q0 < P; q0 += n0)
      for (std::size_t i = 0; i < n0; ++i) {
        const std::size_t q = q0 + i;
        const bool ok = level ? L[q] <= ltol : J[q] < inf_cost;
        if (!ok) continue;
        reach[q] = true;
        ++n;
        ilo = std::min(ilo, i);
        ihi = std::max(ihi, i);
      }
    r.diagnostics.reachable_share[k] = static_cast<double>(n) / static_cast<double>(P);
    const double rlo = n ? g.axis(0)[ilo] : std::numeric_limits<double>::quiet_NaN();
    const double rhi = n ? g.axis(0)[ihi] : std::numeric_limits<double>::quiet_NaN();
    r.diagnostics.reachable_lo[k] = rlo;
    r.diagnostics.reachable_hi[k] = rhi;
    if (k >= first_kept) {
      r.cost[k] = J;
      if (level) r.level[k] = L;
    }
  };
  record_stage(K, Jn, Ln);

  const unsigned threads = detail::threads_for(opt, P, C);
  r.diagnostics.threads = threads;
  std::unique_ptr<detail::ThreadPool> pool;
  if (threads > 1) pool = std::make_unique<detail::ThreadPool>(threads);

  const std::size_t n0 = g.extent(0);
  const std::size_t seg_per_row = (n0 + detail::segment_length - 1) / detail::segment_length;
  const std::size_t tasks = detail::segments_of(g);
  // stage-free point data: every segment's, computed at the first stage and kept
  std::vector<detail::PointStore<PointData, detail::segment_length>> pd_cache(
      detail::caches_point_data<M>(opt) ? tasks : 0);
  const std::vector<double>& ax0 = g.axis(0).points();

  struct Bad {
    std::size_t task = std::numeric_limits<std::size_t>::max(), c = 0, i = 0;
    StepResult<N> res{};
  };
  constexpr std::size_t L = detail::segment_length;
#if defined(DPEMS_HAVE_AVX512_PASS2)
  constexpr std::size_t batch_size = detail::control_batch;
#endif
  struct Scratch {
    // best cost over controls whose next state is strictly inside the level set (bJ), within
    // the tolerance band (bJt), and the smallest level value (bL, with its cost jL); the
    // argmins aJ, aJt, aL are control indices held in doubles (-1: none yet)
    alignas(64) double bJ[L], bJt[L], bL[L], jL[L];
    alignas(64) double aJ[L], aJt[L], aL[L];
    // pass 1 output: next states (one row per state), stage costs, feasibility
    alignas(64) double nx[N][L];
    alignas(64) double cost[L];
    alignas(64) double feas[L], okv[L], nfv[L];
#if defined(DPEMS_HAVE_AVX512_PASS2)
    // AVX-512 kernel: pass 1 results of a batch of controls (N next-state rows, costs,
    // feasibility, L apart each) and the batch's control indices
    alignas(64) double batch[batch_size][(N + 2) * L];
    double batch_controls[batch_size];
    // fused kernel: the segment's axis-0 values (padded to L) and the batch's prepared parts
    alignas(64) double x0s[L];
    const Prepared* batch_preps[batch_size];
#endif
    alignas(64) double inb[L];  // 1.0 inside the stage's bounds (a double: see pass2)
    detail::PointStore<PointData, L> pd;
    std::size_t evals = 0, infeasible = 0;
    std::size_t window_blocks = 0, gather_blocks = 0, consecutive_blocks = 0;
    Bad bad;
  };
  std::vector<std::unique_ptr<Scratch>> scratch(threads);
  for (auto& sp : scratch) sp = std::make_unique<Scratch>();
  std::vector<Prepared> prepared(split && opt.use_split ? C : 0);
  std::vector<unsigned char> veto(C, 0);
  const detail::FastGrid<N> fg(g);
  bool uniform = true;
  for (std::size_t d = 0; d < N; ++d) uniform = uniform && g.axis(d).is_uniform();
#if defined(DPEMS_HAVE_AVX512_PASS2)
  // one- and two-state grids with uniform axes take the AVX-512 pass 2
  constexpr bool avx_dims = N <= 2;
  // (the boundary-line method has its own pass 2)
  const bool avx = opt.kernel == Kernel::automatic && !bline && avx_dims && uniform &&
                   detail::avx512_available();
  detail::Avx512Axes<(avx_dims ? N : 1)> avx_axes{};
  if constexpr (avx_dims) {
    for (std::size_t d = 0; d < N; ++d) {
      avx_axes.lo[d] = fg.lo[d];
      avx_axes.inv_step[d] = fg.inv_step[d];
      avx_axes.max_cell[d] = fg.max_cell[d];
      avx_axes.clamp_lo[d] = clamp ? g.axis(d).lo() : -std::numeric_limits<double>::infinity();
      avx_axes.clamp_hi[d] = clamp ? g.axis(d).hi() : std::numeric_limits<double>::infinity();
    }
    avx_axes.stride1 = N == 2 ? static_cast<std::int64_t>(g.stride(N - 1)) : 0;
    avx_axes.table_size = static_cast<std::int64_t>(P);
  }
  // point-split models have the model pass fused into the AVX-512 kernel
  r.diagnostics.kernel =
      !avx ? "portable"
           : (PointSplitModel<M> && split && opt.use_split ? "avx512-fused" : "avx512");
#else
  r.diagnostics.kernel = "portable";
#endif

  for (std::size_t kk = K; kk-- > 0;) {
    const std::size_t k = kk;
    if (opt.cancel && opt.cancel->load())
      throw Cancelled(std::string("dpems: backward: cancelled at stage ") + std::to_string(k));
    const Stage st = p.stage(k);
    const typename M::Exogenous& w = p.exogenous[k];
    const Box<N> cur = p.bounds_at(k), nxt = p.bounds_at(k + 1);
    if constexpr (split) {
      if (opt.use_split) {
        for (std::size_t c = 0; c < C; ++c) {
          prepared[c] = p.model.prepare(cvals[c], w, st);
          if constexpr (HasPreparedFeasible<Prepared>) veto[c] = prepared[c].feasible ? 0 : 1;
        }
      }
    }
    if constexpr (N == 1) {
      if (bline) r.boundary[k] = detail::boundary_stage(p, k, r.boundary[k + 1], Jn, slack[0]);
    }
    const double* jn = Jn.data();
    const double* ln = level ? Ln.data() : nullptr;
    State<N> nlo, nhi;
    for (std::size_t d = 0; d < N; ++d) {
      nlo[d] = nxt.lo[d] - slack[d];
      nhi[d] = nxt.hi[d] + slack[d];
    }
#if defined(DPEMS_HAVE_AVX512_PASS2)
    if constexpr (avx_dims)
      for (std::size_t d = 0; d < N; ++d) {
        avx_axes.next_lo[d] = nlo[d];
        avx_axes.next_hi[d] = nhi[d];
      }
#endif

    // Mode 0: monolithic step; 1: split (prepare + step_prepared); 2: split with point data.
    auto run_task = [&]<int Mode>(std::size_t task, unsigned worker) {
      Scratch& s = *scratch[worker];
      const std::size_t row = task / seg_per_row;
      const std::size_t i0 = (task % seg_per_row) * L;
      const std::size_t i1 = std::min(n0, i0 + L);
      const std::size_t base = row * n0;
      const std::size_t len = i1 - i0;
      State<N> x = g.point(base);
      std::size_t active = 0;
      detail::PointStore<PointData, L>& pd = pd_cache.empty() ? s.pd : pd_cache[task];
      const bool fill_pd = pd_cache.empty() || k + 1 == K;
      for (std::size_t t = 0; t < len; ++t) {
        x[0] = ax0[i0 + t];
        s.inb[t] = detail::inside(x, cur, slack) ? 1.0 : 0.0;
        active += s.inb[t] != 0.0 ? 1 : 0;
        s.bJ[t] = s.bJt[t] = s.bL[t] = std::numeric_limits<double>::infinity();
        s.jL[t] = inf_cost;
        s.aJ[t] = s.aJt[t] = s.aL[t] = -1.0;
        if constexpr (Mode == 2)
          if (fill_pd) pd.set(t, detail::point_data_of(p.model, x, st));
      }
      // Pass 1: the model for every point of the segment, control c, into (nx, cost, feas)
      // with rows L apart (a loop the compiler can vectorise when the model's per-point code is
      // branch-free).
      const auto model_pass = [&](std::size_t c, double* nx, double* cost, double* feas) {
        if constexpr (Mode == 2)
          detail::pass1_point(p.model, ax0.data() + i0, x, pd, prepared[c], st, len, nx, cost, feas,
                              s.inb);
        else
          for (std::size_t t = 0; t < len; ++t) {
            x[0] = ax0[i0 + t];
            StepResult<N> res;
            if constexpr (Mode == 1)
              res = detail::split_step<true>(p.model, x, prepared[c], st);
            else
              res = p.model.step(x, cvals[c], w, st);
            for (std::size_t d = 0; d < N; ++d) nx[d * L + t] = res.next[d];
            cost[t] = res.cost;
            feas[t] = (res.feasible & (s.inb[t] != 0.0)) ? 1.0 : 0.0;
          }
      };
      // rare: the first feasible point of control c with a non-finite result, for the message
      const auto find_bad = [&](std::size_t c, const double* nx, const double* cost,
                                const double* feas) {
        for (std::size_t t = 0; t < len; ++t) {
          bool finite = std::isfinite(cost[t]);
          for (std::size_t d = 0; d < N; ++d) finite = finite && std::isfinite(nx[d * L + t]);
          if (feas[t] != 0.0 && !finite &&
              (task < s.bad.task || (task == s.bad.task && c < s.bad.c))) {
            StepResult<N> r;
            for (std::size_t d = 0; d < N; ++d) r.next[d] = nx[d * L + t];
            r.cost = cost[t];
            s.bad = Bad{task, c, i0 + t, r};
            return;
          }
        }
      };
      // a segment without a point inside the stage's bounds needs no evaluation
      const std::size_t Cs = active != 0 ? C : 0;
#if defined(DPEMS_HAVE_AVX512_PASS2)
      if (avx) {
        // Point-split models (mode 2): passes 1 and 2 fused per block of 8 points. Others:
        // pass 1 for a batch of controls, then pass 2 over the batch. Both keep the running
        // minima in registers over the batch and count reachable and non-finite points.
        constexpr bool fused = Mode == 2;
        std::size_t nb = 0;
        const auto flush = [&]<bool Lv, bool Cl>() {
          if constexpr (avx_dims) {
            detail::Avx512PathCounts paths;
            const detail::Avx512Minima mins{s.bJ, s.aJ, s.bJt, s.aJt, s.bL, s.aL, s.jL};
            if constexpr (fused)
              detail::fused_avx512<N, Lv, Cl>(avx_axes, p.model, s.x0s, x, pd, s.batch_preps,
                                              s.batch_controls, nb, st, len, s.inb, jn, ln, ltol,
                                              mins, paths);
            else
              detail::pass2_avx512<N, Lv, Cl, L>(avx_axes, &s.batch[0][0], s.batch_controls, nb,
                                                 len, jn, ln, ltol, mins, nullptr, nullptr, paths);
            s.window_blocks += paths.window;
            s.gather_blocks += paths.gather;
            s.consecutive_blocks += paths.consecutive;
            s.infeasible += nb * active - paths.reachable;
            if (paths.nonfinite != 0)
              for (std::size_t b = 0; b < nb; ++b) {
                const auto c = static_cast<std::size_t>(s.batch_controls[b]);
                double* slot = s.batch[b];
                if constexpr (fused) model_pass(c, slot, slot + N * L, slot + (N + 1) * L);
                find_bad(c, slot, slot + N * L, slot + (N + 1) * L);
              }
          }
          nb = 0;
        };
        const auto run_batch = [&] {
          if (level)
            clamp ? flush.template operator()<true, true>()
                  : flush.template operator()<true, false>();
          else
            clamp ? flush.template operator()<false, true>()
                  : flush.template operator()<false, false>();
        };
        if constexpr (fused)
          for (std::size_t t = 0; t < L; ++t) s.x0s[t] = ax0[i0 + std::min(t, len - 1)];
        for (std::size_t c = 0; c < Cs; ++c) {
          if (veto[c]) continue;
          s.evals += active;
          if constexpr (fused) {
            s.batch_preps[nb] = &prepared[c];
          } else {
            double* slot = s.batch[nb];
            model_pass(c, slot, slot + N * L, slot + (N + 1) * L);
          }
          s.batch_controls[nb++] = static_cast<double>(c);
          if (nb == batch_size) run_batch();
        }
        if (nb != 0) run_batch();
      } else
#endif
        for (std::size_t c = 0; c < Cs; ++c) {
          if (veto[c]) continue;
          s.evals += active;
          model_pass(c, &s.nx[0][0], s.cost, s.feas);
          // Pass 2: bounds, interpolation of the next stage's tables, running minimum.
          const auto call = [&]<bool Lv, bool U>() {
            detail::pass2<N, Lv, U>(fg, nlo, nhi, clamp, &s.nx[0][0], s.cost, s.feas, len, jn, ln,
                                    ltol, static_cast<double>(c), s.bJ, s.aJ, s.bJt, s.aJt, s.bL,
                                    s.aL, s.jL, s.okv, s.nfv);
          };
          if (bline) {
            if constexpr (N == 1)
              detail::boundary_pass2(g.axis(0), r.boundary[k + 1], nlo[0], nhi[0], slack[0],
                                     &s.nx[0][0], s.cost, s.feas, len, jn, static_cast<double>(c),
                                     s.bJ, s.aJ, s.okv, s.nfv);
          } else if (level) {
            uniform ? call.template operator()<true, true>()
                    : call.template operator()<true, false>();
          } else {
            uniform ? call.template operator()<false, true>()
                    : call.template operator()<false, false>();
          }
          double infeasible = 0, bad_here = 0;
          for (std::size_t t = 0; t < len; ++t) {
            infeasible += s.inb[t] - s.okv[t];
            bad_here += s.nfv[t];
          }
          s.infeasible += static_cast<std::size_t>(infeasible);
          if (bad_here != 0.0) find_bad(c, &s.nx[0][0], s.cost, s.feas);
        }
      for (std::size_t t = 0; t < len; ++t) {
        const std::size_t q = base + i0 + t;
        double arg = 0;
        double J = inf_cost, Lv = inf_cost;
        if (s.inb[t] != 0.0) {
          if (level) {
            if (s.aJ[t] >= 0) {
              J = s.bJ[t];
              arg = s.aJ[t];
            } else if (s.aJt[t] >= 0) {
              J = s.bJt[t];
              arg = s.aJt[t];
            } else if (s.aL[t] >= 0) {
              J = s.jL[t];
              arg = s.aL[t];
            }
            if (s.aL[t] >= 0) Lv = s.bL[t];
          } else if (s.aJ[t] >= 0) {
            J = std::min(s.bJ[t], inf_cost);
            arg = s.aJ[t];
          }
          if constexpr (N == 1) {
            // outside the boundary lines nothing reaches the target
            const detail::BoundaryStage& bl = bline ? r.boundary[k] : detail::BoundaryStage{};
            if (bline &&
                (bl.empty || ax0[i0 + t] < bl.lo - slack[0] || ax0[i0 + t] > bl.hi + slack[0])) {
              J = inf_cost;
              arg = 0;
            }
          }
        }
        Jc[q] = J;
        if (level) Lc[q] = Lv;
        r.control_map.set(k, q, static_cast<std::uint32_t>(arg));
      }
    };
    const int mode = !(split && opt.use_split) ? 0 : (PointSplitModel<M> ? 2 : 1);
    const std::function<void(std::size_t, unsigned)> job = [&](std::size_t t, unsigned wk) {
      if constexpr (PointSplitModel<M>) {
        if (mode == 2) return run_task.template operator()<2>(t, wk);
      }
      if constexpr (split) {
        if (mode == 1) return run_task.template operator()<1>(t, wk);
      }
      run_task.template operator()<0>(t, wk);
    };
    if (pool)
      pool->run(tasks, job);
    else
      for (std::size_t t = 0; t < tasks; ++t) job(t, 0);

    const Bad* worst = nullptr;
    for (const auto& sp : scratch)
      if (sp->bad.task != std::numeric_limits<std::size_t>::max() &&
          (!worst || sp->bad.task < worst->task ||
           (sp->bad.task == worst->task && sp->bad.c < worst->c)))
        worst = &sp->bad;
    if (worst) {
      State<N> x = g.point((worst->task / seg_per_row) * n0);
      x[0] = ax0[worst->i];
      const Control<Mc> u = cvals[worst->c];
      throw RuntimeFailure(detail::message(
          std::string("model step at stage ") + std::to_string(k) + ", state " +
              detail::state_str(x) + ", control " + detail::vec_str(u.data(), Mc),
          "a finite cost and next state for a feasible point",
          std::string("cost = ") + detail::num(worst->res.cost) +
              ", next = " + detail::state_str(worst->res.next),
          "return feasible = false where the model is undefined (e.g. outside its maps)"));
    }
    Jn.swap(Jc);
    if (level) Ln.swap(Lc);
    record_stage(k, Jn, Ln);
    if (opt.progress) opt.progress(K - k, K);
  }
  r.cost0 = Jn;
  if (level) r.level0 = Ln;
  for (const auto& sp : scratch) {
    r.diagnostics.evaluations += sp->evals;
    r.diagnostics.infeasible_arcs += sp->infeasible;
    r.diagnostics.window_blocks += sp->window_blocks;
    r.diagnostics.gather_blocks += sp->gather_blocks;
    r.diagnostics.consecutive_blocks += sp->consecutive_blocks;
  }
  r.diagnostics.infeasible_share = r.diagnostics.evaluations
                                       ? static_cast<double>(r.diagnostics.infeasible_arcs) /
                                             static_cast<double>(r.diagnostics.evaluations)
                                       : 0.0;
  for (const auto& b : r.boundary) {
    r.diagnostics.boundary_lo.push_back(b.empty ? std::numeric_limits<double>::quiet_NaN() : b.lo);
    r.diagnostics.boundary_hi.push_back(b.empty ? std::numeric_limits<double>::quiet_NaN() : b.hi);
  }
  r.diagnostics.control_map_bytes = r.control_map.bytes();
  r.diagnostics.index_bytes = r.control_map.width();
  r.diagnostics.backward_s = detail::seconds_since(t0);
  return r;
}

namespace detail {

template <class M>
void check_backward_matches(const Problem<M>& p, const BackwardOf<M>& b) {
  if (b.stages != p.stages() || b.states.size() != p.states.size() ||
      b.controls.size() != p.controls.size())
    fail_input("forward",
               std::string("a backward result of this problem (") + std::to_string(p.stages()) +
                   " stages, " + std::to_string(p.states.size()) + " points, " +
                   std::to_string(p.controls.size()) + " controls)",
               std::to_string(b.stages) + " stages, " + std::to_string(b.states.size()) +
                   " points, " + std::to_string(b.controls.size()) + " controls",
               "run backward() on the same problem first");
}

template <class M>
void check_x0(const Problem<M>& p, const State<M::state_dim>& x0) {
  for (std::size_t i = 0; i < M::state_dim; ++i)
    if (!std::isfinite(x0[i]) || !p.states.axis(i).contains(x0[i]))
      fail_input("x0",
                 std::string("a start state inside the grid on state ") + std::to_string(i) + " [" +
                     num(p.states.axis(i).lo()) + ", " + num(p.states.axis(i).hi()) + "]",
                 num(x0[i]), "extend the state grid or change x0");
}

/// Fills signal names and sizes for a trajectory of K stages.
template <class M>
void init_signals(SolutionOf<M>& s, std::size_t K) {
  if constexpr (HasSignals<M>) {
    for (const auto& n : M::signal_names) s.signal_names.emplace_back(n);
    s.signals.assign(M::signal_names.size(), std::vector<double>(K, 0.0));
  } else {
    (void)s;
    (void)K;
  }
}

template <class M>
void record_signals(SolutionOf<M>& s, const M& m, std::size_t k, const State<M::state_dim>& x,
                    const Control<M::control_dim>& u, const typename M::Exogenous& w,
                    const Stage& st) {
  if constexpr (HasSignals<M>) {
    const auto v = m.signals(x, u, w, st);
    for (std::size_t j = 0; j < v.size(); ++j) s.signals[j][k] = v[j];
  } else {
    (void)s, (void)m, (void)k, (void)x, (void)u, (void)w, (void)st;
  }
}

/// Share of the interpolation weight of x that falls on grid points from which the target is
/// reachable at stage k (1: every corner that x depends on is reachable).
template <std::size_t N, std::size_t Mc>
double reachable_weight(const BackwardResult<N, Mc>& b, std::size_t k, const State<N>& x) {
  const Stencil<N> st = stencil(b.states, x);
  double sum = 0.0;
  for (std::size_t corner = 0; corner < (std::size_t{1} << N); ++corner) {
    const auto [w, o] = corner_of(b.states, st, corner);
    if (w > 0 && b.reachable[k][o]) sum += w;
  }
  return sum;
}

/// Policy-based candidates at (k, x), best first: the multilinear blend of the stored controls
/// over the reachable corners (all corners when none is reachable; nearest corner for discrete
/// axes), then each corner's own control by decreasing weight.
template <std::size_t N, std::size_t Mc>
std::vector<Control<Mc>> policy_candidates(const BackwardResult<N, Mc>& b, std::size_t k,
                                           const State<N>& x) {
  constexpr std::size_t corners = std::size_t{1} << N;
  const Stencil<N> st = stencil(b.states, x);
  std::array<double, corners> wt{};
  std::array<std::size_t, corners> off{};
  bool any_reach = false;
  for (std::size_t corner = 0; corner < corners; ++corner) {
    const auto [w, o] = corner_of(b.states, st, corner);
    wt[corner] = w;
    off[corner] = o;
    if (w > 0 && b.reachable[k][o]) any_reach = true;
  }
  std::array<std::size_t, corners> order{};
  double sum = 0.0;
  for (std::size_t corner = 0; corner < corners; ++corner) {
    order[corner] = corner;
    if (any_reach && !b.reachable[k][off[corner]]) wt[corner] = 0.0;
    sum += wt[corner];
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t l, std::size_t r) { return wt[l] > wt[r]; });
  std::vector<Control<Mc>> out;
  out.reserve(corners + 1);
  const Control<Mc> uh = b.controls.control(b.control_index(k, off[order[0]]));
  Control<Mc> u{};
  for (std::size_t corner = 0; corner < corners; ++corner) {
    if (!(wt[corner] > 0.0)) continue;
    const Control<Mc> uc = b.controls.control(b.control_index(k, off[corner]));
    for (std::size_t d = 0; d < Mc; ++d) u[d] += wt[corner] / sum * uc[d];
  }
  for (std::size_t d = 0; d < Mc; ++d)
    if (b.controls.is_discrete(d)) u[d] = uh[d];
  out.push_back(sum > 0 ? u : uh);
  for (std::size_t i = 0; i < corners; ++i)
    if (wt[order[i]] > 0.0 || (i == 0 && !(sum > 0)))
      out.push_back(b.controls.control(b.control_index(k, off[order[i]])));
  return out;
}

/// Value-based choice at (k, x): the control minimising stage cost + J_{k+1} (restricted to the
/// level set with the level-set method). Returns false when no control is feasible.
template <class M>
bool value_control(const Problem<M>& p, const BackwardOf<M>& b, const Options& opt, std::size_t k,
                   const State<M::state_dim>& x, Control<M::control_dim>& out) {
  constexpr std::size_t N = M::state_dim;
  const bool level = b.method == FinalStateMethod::level_set;
  const Stage st = p.stage(k);
  const Box<N> nxt = p.bounds_at(k + 1);
  const State<N> slack = bound_slack(p.states);
  // Same choice as the backward pass: strictly inside the level set first, then within the
  // tolerance band, then the smallest level value.
  constexpr double inf = std::numeric_limits<double>::infinity();
  double bJ = inf, bJt = inf, bL = inf;
  std::size_t aJ = 0, aJt = 0, aL = 0;
  bool haveJ = false, haveJt = false, haveL = false;
  for (std::size_t c = 0; c < p.controls.size(); ++c) {
    const auto u = p.controls.control(c);
    StepResult<N> res = p.model.step(x, u, p.exogenous[k], st);
    if (!res.feasible) continue;
    if (opt.out_of_grid == OutOfGrid::clamp)
      for (std::size_t d = 0; d < N; ++d)
        res.next[d] = std::clamp(res.next[d], p.states.axis(d).lo(), p.states.axis(d).hi());
    if (!inside(res.next, nxt, slack)) continue;
    const Stencil<N> sten = stencil(p.states, res.next);
    double j = res.cost + blend(p.states, b.cost[k + 1].data(), sten);
    if constexpr (N == 1) {
      if (b.method == FinalStateMethod::boundary_line) {
        const BoundaryStage& bl = b.boundary[k + 1];
        const double v = res.next[0];
        if (bl.empty || v < bl.lo - slack[0] || v > bl.hi + slack[0]) continue;
        j = res.cost + boundary_interp(p.states.axis(0), b.cost[k + 1].data(), bl,
                                       std::min(std::max(v, bl.lo), bl.hi));
      }
    }
    if (level) {
      const double l = blend(p.states, b.level[k + 1].data(), sten);
      if (l <= 0.0 && j < bJ) {
        bJ = j;
        aJ = c;
        haveJ = true;
      }
      if (l <= b.level_tolerance && j < bJt) {
        bJt = j;
        aJt = c;
        haveJt = true;
      }
      if (l < bL) {
        bL = l;
        aL = c;
        haveL = true;
      }
    } else if (j < bJ) {
      bJ = j;
      aJ = c;
      haveJ = true;
    }
  }
  if (!haveJ && !haveJt && !haveL) return false;
  out = p.controls.control(haveJ ? aJ : (haveJt ? aJt : aL));
  return true;
}

}  // namespace detail

/// Simulates the optimal trajectory from x0 using a backward pass of the same problem.
/// `opt.forward` selects policy- or value-based control (value needs kept cost tables).
template <class M>
SolutionOf<M> forward(const Problem<M>& p, const BackwardOf<M>& b, const State<M::state_dim>& x0,
                      const Options& opt = {}) {
  constexpr std::size_t N = M::state_dim;
  constexpr std::size_t Mc = M::control_dim;
  const auto t0 = std::chrono::steady_clock::now();
  detail::check_backward_matches(p, b);
  detail::check_x0(p, x0);
  const bool value = opt.forward == ForwardMode::value ||
                     (opt.forward == ForwardMode::automatic && b.has_cost_tables());
  // automatic: value-based wherever the next stage's table was kept (the tail), policy before
  const auto value_at = [&](std::size_t k) {
    return value || (opt.forward == ForwardMode::automatic && b.has_cost_table(k + 1));
  };
  if (value && !b.has_cost_tables())
    detail::fail_input("forward",
                       "a backward result with every stage's cost-to-go table for "
                       "value-based forward simulation",
                       "a result without them",
                       "set Options::keep_cost_to_go = true for backward(), or call solve()");
  const std::size_t K = p.stages();
  const State<N> slack = detail::bound_slack(p.states);
  const bool level = b.method == FinalStateMethod::level_set;

  SolutionOf<M> s;
  s.diagnostics = b.diagnostics;
  s.diagnostics.forward_mode = value ? ForwardMode::value : ForwardMode::policy;
  detail::init_signals<M>(s, K);

  if (!detail::inside(x0, p.bounds_at(0), slack)) {
    s.status = Status::infeasible_start;
    s.lost_at_stage = 0;
    s.message =
        std::string("x0 = ") + detail::state_str(x0) + " violates the state bounds of stage 0";
    s.signals.assign(s.signals.size(), {});
    s.diagnostics.forward_s = detail::seconds_since(t0);
    return s;
  }
  const double j0 = interpolate(p.states, b.cost0.data(), x0);
  bool reachable = level ? interpolate(p.states, b.level0.data(), x0) <= b.level_tolerance
                         : j0 < b.infeasible_cost;
  const bool bline = b.method == FinalStateMethod::boundary_line;
  if constexpr (N == 1) {
    if (bline)
      reachable = !b.boundary[0].empty && x0[0] >= b.boundary[0].lo - slack[0] &&
                  x0[0] <= b.boundary[0].hi + slack[0];
  }

  s.states.reserve(K + 1);
  s.controls.reserve(K);
  s.stage_costs.reserve(K);
  s.states.push_back(x0);
  State<N> x = x0;
  bool broke = false;
  for (std::size_t k = 0; k < K && !broke; ++k) {
    const Stage st = p.stage(k);
    const typename M::Exogenous& w = p.exogenous[k];
    const Box<N> nxt = p.bounds_at(k + 1);
    auto try_control = [&](const Control<Mc>& u, StepResult<N>& res) {
      res = p.model.step(x, u, w, st);
      if (!res.feasible) return false;
      for (std::size_t d = 0; d < N; ++d)
        if (!std::isfinite(res.next[d]) || !std::isfinite(res.cost)) return false;
      if (opt.out_of_grid == OutOfGrid::clamp)
        for (std::size_t d = 0; d < N; ++d)
          res.next[d] = std::clamp(res.next[d], p.states.axis(d).lo(), p.states.axis(d).hi());
      return detail::inside(res.next, nxt, slack);
    };
    Control<Mc> u{};
    StepResult<N> res;
    bool ok;
    if (value_at(k)) {
      ++s.diagnostics.value_forward_stages;
      ok = detail::value_control(p, b, opt, k, x, u) && try_control(u, res);
    } else {
      // The blended control is the policy; near the border of the reachable set it can be
      // infeasible or lead out of that set, so the corners' own controls are tried next and the
      // candidate whose next state depends most on reachable grid points wins.
      ok = false;
      double best_score = -1.0;
      std::vector<Control<Mc>> cands = detail::policy_candidates(b, k, x);
      if constexpr (N == 1) {
        if (bline && !b.boundary[k].empty) {
          // at or beyond a line the line's own control comes first (Sundström et al.)
          const detail::BoundaryStage& bl = b.boundary[k];
          const auto ulo = b.controls.control(bl.control_lo);
          const auto uhi = b.controls.control(bl.control_hi);
          if (x[0] <= bl.lo + slack[0]) cands.insert(cands.begin(), ulo);
          if (x[0] >= bl.hi - slack[0]) cands.insert(cands.begin(), uhi);
          cands.push_back(ulo);
          cands.push_back(uhi);
        }
      }
      for (const Control<Mc>& cand : cands) {
        StepResult<N> r;
        if (!try_control(cand, r)) continue;
        double score = detail::reachable_weight(b, k + 1, r.next);
        if constexpr (N == 1) {
          if (bline) {
            const detail::BoundaryStage& bl = b.boundary[k + 1];
            score = (!bl.empty && r.next[0] >= bl.lo - slack[0] && r.next[0] <= bl.hi + slack[0])
                        ? 1.0
                        : 0.0;
          }
        }
        if (score > best_score) {
          best_score = score;
          u = cand;
          res = r;
          ok = true;
        }
        if (score >= 1.0) break;
      }
    }
    if (!ok) {
      s.status = Status::trajectory_infeasible;
      s.lost_at_stage = k;
      s.message =
          std::string("no feasible control at stage ") + std::to_string(k) + ", state " +
          detail::state_str(x) +
          (value_at(k) ? "" : " (policy interpolation); try ForwardMode::value or a finer grid");
      broke = true;
      break;
    }
    detail::record_signals(s, p.model, k, x, u, w, st);
    s.controls.push_back(u);
    s.stage_costs.push_back(res.cost);
    x = res.next;
    s.states.push_back(x);
  }
  if (!broke) {
    double total = 0.0;
    for (double c : s.stage_costs) total += c;
    if constexpr (HasTerminalCost<M>) total += static_cast<double>(p.model.terminal_cost(x));
    s.total_cost = total;
    // With the level set, a miss within its tolerance band counts as reaching the target.
    const bool in_target =
        detail::inside(x, p.target, slack) ||
        (level && detail::target_level(x, p.target, p.states) <= b.level_tolerance);
    if (!in_target) {
      s.status = Status::target_missed;
      s.lost_at_stage = K;
      s.message =
          std::string("the trajectory ends at ") + detail::state_str(x) + ", outside the target";
    } else {
      s.status = Status::optimal;
      s.message = "optimal";
    }
  }
  if (!reachable) {
    // No fabricated trajectory: report where the best-effort path broke, and nothing else.
    const std::size_t lost = broke ? s.lost_at_stage : K;
    s = SolutionOf<M>{};
    s.diagnostics = b.diagnostics;
    s.diagnostics.forward_mode = value ? ForwardMode::value : ForwardMode::policy;
    s.status = Status::target_unreachable;
    s.lost_at_stage = lost;
    s.message = std::string("the final-state target cannot be reached from x0 = ") +
                detail::state_str(x0) + " (the best-effort path breaks at stage " +
                std::to_string(lost) + ")";
    detail::init_signals<M>(s, 0);
  } else if (broke) {
    s.total_cost = std::numeric_limits<double>::infinity();
  }
  s.diagnostics.forward_s = detail::seconds_since(t0);
  return s;
}

namespace detail {
/// Bytes that kept cost-to-go tables may take for the forward simulation: min(1 GiB, half the
/// memory limit).
inline std::size_t forward_table_budget(const Options& opt) {
  const std::size_t limit = memory_limit(opt);
  std::size_t budget = std::size_t{1} << 30;
  if (limit) budget = std::min(budget, limit / 2);
  return budget;
}
/// Bytes of one stage's kept tables (cost, and level with the level set).
template <class M>
std::size_t stage_table_bytes(const Problem<M>& p, const Options& opt) {
  return p.states.size() * sizeof(double) *
         (opt.final_state == FinalStateMethod::level_set ? 2 : 1);
}
}  // namespace detail

/// Resolves ForwardMode::automatic for a problem: value-based when every stage's cost table fits
/// in min(1 GiB, half the memory limit), policy-based otherwise (then `solve()` keeps the
/// tables of as many of the last stages as fit, and the forward pass is value-based over them).
template <class M>
ForwardMode resolve_forward_mode(const Problem<M>& p, const Options& opt) {
  if (opt.forward != ForwardMode::automatic) return opt.forward;
  const std::size_t all = (p.stages() + 1) * detail::stage_table_bytes(p, opt);
  return all <= detail::forward_table_budget(opt) ? ForwardMode::value : ForwardMode::policy;
}

/// Backward pass and forward simulation from x0. With ForwardMode::value (or automatic, when it
/// resolves to value) every stage's cost table is kept.
template <class M>
SolutionOf<M> solve(const Problem<M>& p, const State<M::state_dim>& x0, Options opt = {}) {
  p.validate();
  if (resolve_forward_mode(p, opt) == ForwardMode::value) {
    opt.forward = ForwardMode::value;
    opt.keep_cost_to_go = true;
  } else if (opt.forward == ForwardMode::automatic && !opt.keep_cost_to_go) {
    // not every table fits: keep those of the last stages that do (value-based tail), within
    // the forward budget and within what the rest of the solve leaves of the memory limit
    std::size_t budget = detail::forward_table_budget(opt);
    const std::size_t limit = detail::memory_limit(opt), rest = estimate_memory(p, opt).total();
    if (limit) budget = std::min(budget, limit > rest ? limit - rest : std::size_t{0});
    const std::size_t tail = budget / std::max<std::size_t>(1, detail::stage_table_bytes(p, opt));
    opt.keep_last_stages = std::max(opt.keep_last_stages, std::min(tail, p.stages() + 1));
  }
  // Reject a bad x0 before the (possibly long) backward pass.
  detail::check_x0(p, x0);
  const BackwardOf<M> b = backward(p, opt);
  return forward(p, b, x0, opt);
}

/// Applies a given control sequence (one per stage) from x0 with the model alone: no grid, no
/// bounds, no target. Status `trajectory_infeasible` at the first infeasible step.
template <class M>
SolutionOf<M> simulate(const Problem<M>& p, const State<M::state_dim>& x0,
                       const std::vector<Control<M::control_dim>>& controls) {
  constexpr std::size_t N = M::state_dim;
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t K = p.stages();
  if (controls.size() != K)
    detail::fail_input("simulate", std::string("one control per stage (") + std::to_string(K) + ")",
                       std::to_string(controls.size()) + " controls",
                       "pass the controls of a solution of a problem with the same stages");
  SolutionOf<M> s;
  detail::init_signals<M>(s, K);
  s.states.push_back(x0);
  State<N> x = x0;
  for (std::size_t k = 0; k < K; ++k) {
    const Stage st = p.stage(k);
    const StepResult<N> res = p.model.step(x, controls[k], p.exogenous[k], st);
    bool ok = res.feasible && std::isfinite(res.cost);
    for (std::size_t d = 0; d < N; ++d) ok = ok && std::isfinite(res.next[d]);
    if (!ok) {
      s.status = Status::trajectory_infeasible;
      s.lost_at_stage = k;
      s.message = std::string("control ") + std::to_string(k) + " is infeasible at state " +
                  detail::state_str(x);
      s.diagnostics.forward_s = detail::seconds_since(t0);
      return s;
    }
    detail::record_signals(s, p.model, k, x, controls[k], p.exogenous[k], st);
    s.controls.push_back(controls[k]);
    s.stage_costs.push_back(res.cost);
    x = res.next;
    s.states.push_back(x);
  }
  double total = 0.0;
  for (double c : s.stage_costs) total += c;
  if constexpr (HasTerminalCost<M>) total += static_cast<double>(p.model.terminal_cost(x));
  s.total_cost = total;
  s.status = Status::optimal;
  s.message = "simulated";
  s.diagnostics.forward_s = detail::seconds_since(t0);
  return s;
}

}  // namespace dpems
