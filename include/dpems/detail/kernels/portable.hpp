#pragma once
/// \file detail/kernels/portable.hpp
/// The portable backward kernel: pass 1 (the model at every point of a segment, for one
/// control) and pass 2 (admission, multilinear interpolation of the next stage's tables, running
/// minima), written so that GCC and clang vectorise them on any CPU. Pass 2 applies the
/// admission rule of detail/admission.hpp lane by lane.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>

#include "dpems/concepts.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/grid.hpp"
#include "dpems/interpolation.hpp"

namespace dpems::detail {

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

/// Pass 1 of the backward kernel for plain and split models (form F): the model at every point
/// of a segment for one control, as pass1_point, and never inlined for the same reason. Inside
/// the engine's large segment function GCC left the user-style models' functions out of line
/// (a call per arc: 42 % of a plain-form run was the call of a motor model that depends on the
/// stage alone).
template <ModelForm F, class M, class P>
void pass1_step_loop(const M& m, const double* __restrict x0, State<M::state_dim> x,
                     const Control<M::control_dim>& u, const typename M::Exogenous& w,
                     const P& prep, const Stage& st, std::size_t len, double* __restrict nx,
                     double* __restrict cost, double* __restrict feas,
                     const double* __restrict inb) {
  constexpr std::size_t N = M::state_dim;
  constexpr std::size_t L = segment_length;
  for (std::size_t t = 0; t < len; ++t) {
    State<N> xt = x;
    xt[0] = x0[t];
    const StepResult<N> res = step_in_form<F>(m, xt, u, w, st, prep, PointDataT<M>{});
    for (std::size_t d = 0; d < N; ++d) nx[d * L + t] = res.next[d];
    cost[t] = res.cost;
    feas[t] = (res.feasible & (inb[t] != 0.0)) ? 1.0 : 0.0;
  }
}

/// pass1_step_loop for the plain form, with everything it calls inlined (`flatten`): then the
/// compiler also hoists the parts of `step` that depend on the control and stage alone out of
/// the loop over the points (plain-form runs of the user-style models took 0.87-0.97x the
/// time; the split form, whose prepared part is already hoisted, lost 4-9 % with it).
template <class M, class P>
[[gnu::noinline, gnu::flatten]] void pass1_plain(
    const M& m, const double* __restrict x0, State<M::state_dim> x, const Control<M::control_dim> u,
    const typename M::Exogenous& w, const P& prep, const Stage st, std::size_t len,
    double* __restrict nx, double* __restrict cost, double* __restrict feas,
    const double* __restrict inb) {
  pass1_step_loop<ModelForm::plain>(m, x0, x, u, w, prep, st, len, nx, cost, feas, inb);
}

/// pass1_step_loop for the split form.
template <class M, class P>
[[gnu::noinline]] void pass1_split(const M& m, const double* __restrict x0, State<M::state_dim> x,
                                   const Control<M::control_dim> u, const typename M::Exogenous& w,
                                   const P& prep, const Stage st, std::size_t len,
                                   double* __restrict nx, double* __restrict cost,
                                   double* __restrict feas, const double* __restrict inb) {
  pass1_step_loop<ModelForm::split>(m, x0, x, u, w, prep, st, len, nx, cost, feas, inb);
}

/// Pass 1 of the vector kernels for plain and split models: the model at every point of a
/// segment for a full batch of B controls, the points outer and the batch's controls inner
/// (unrolled), results into out[b] (N rows of next states, costs, feasibility; `stride` apart).
/// What a step computes from the state alone (a plain or split step evaluates its battery at x
/// for every control) is then computed once per point for the batch, and what it computes from
/// the control alone is still hoisted out of the loop over the points. Never inlined, as
/// pass1_point.
template <ModelForm F, std::size_t B, class M, class P>
[[gnu::noinline, gnu::flatten]] void pass1_batch(const M& m, const double* __restrict x0,
                                                 State<M::state_dim> x,
                                                 const std::array<Control<M::control_dim>, B> us,
                                                 const std::array<P, B>& preps,
                                                 const typename M::Exogenous& w, const Stage st,
                                                 std::size_t len, double* __restrict out,
                                                 std::size_t stride, const double* __restrict inb) {
  constexpr std::size_t N = M::state_dim;
  constexpr std::size_t L = segment_length;
  for (std::size_t t = 0; t < len; ++t) {
    State<N> xt = x;
    xt[0] = x0[t];
    const bool in = inb[t] != 0.0;
#pragma GCC unroll 16
    for (std::size_t b = 0; b < B; ++b) {
      const StepResult<N> res = step_in_form<F>(m, xt, us[b], w, st, preps[b], PointDataT<M>{});
      double* o = out + b * stride;
      for (std::size_t d = 0; d < N; ++d) o[d * L + t] = res.next[d];
      o[N * L + t] = res.cost;
      o[(N + 1) * L + t] = (res.feasible & in) ? 1.0 : 0.0;
    }
  }
}

/// Per-axis constants of a grid for the hot loop: O(1) cell lookup on uniform axes without
/// touching the breakpoint vectors.
template <std::size_t N>
struct FastGrid {
  std::array<double, N> lo{}, inv_step{}, max_cell{};
  std::array<std::size_t, N> stride{};
  const Grid<N>* grid;

  explicit FastGrid(const Grid<N>& g) : grid(&g) {
    for (std::size_t i = 0; i < N; ++i) {
      lo[i] = g.axis(i).lo();
      inv_step[i] = g.axis(i).inv_step();
      max_cell[i] = static_cast<double>(g.axis(i).size() - 2);
      stride[i] = g.stride(i);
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
                             double* __restrict aL, double* __restrict jL, double* __restrict bLt,
                             double* __restrict okv, double* __restrict nfv) {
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
      const double o0 = bJ[t], o1 = bJt[t], oL = bLt[t];
      const bool rule3 = aJt[t] < 0.0;  // (before this control, see Minima)
      aJ[t] = pick(aJ[t], j0 < o0);
      bJ[t] = std::min(o0, j0);
      aJt[t] = pick(aJt[t], j1 < o1);
      bJt[t] = std::min(o1, j1);
      bL[t] = std::min(bL[t], l);
      // rule 3: a smaller level, or a tie (within level_tie) at a lower cost
      const double dl = l - oL;
      const bool lower = rule3 & ((dl < -level_tie) | ((dl <= level_tie) & (j < jL[t])));
      aL[t] = pick(aL[t], lower);
      bLt[t] = lower ? l : oL;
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

}  // namespace dpems::detail
