#pragma once
/// \file detail/methods/boundary_line.hpp
/// The boundary-line method for one-state problems (Sundström, Ambühl & Guzzella 2010): the
/// lowest and highest state from which the target can still be reached, per stage, found by
/// inverting the dynamics, and interpolation of the cost-to-go that uses the exact cost at a
/// line instead of an infeasible neighbour. Assumes that the next state increases with the state
/// (as SOC and other storage dynamics do).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "dpems/detail/forms.hpp"
#include "dpems/detail/methods/common.hpp"
#include "dpems/error.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"
#include "dpems/solution.hpp"

namespace dpems::detail {

/// Cost-to-go at x in [b.lo, b.hi] on a 1-D grid whose points outside the lines are replaced by
/// the lines themselves (their exact cost).
inline double boundary_interp(const Axis& ax, const double* J, const BoundaryLine& b,
                              double x) noexcept {
  const Axis::Cell c = ax.locate(x);
  double xa = ax[c.index], xb = ax[c.index + 1];
  double va = J[c.index], vb = J[c.index + 1];
  if (xa < b.lo) {
    xa = b.lo;
    va = b.cost_lo;
  }
  if (xb > b.hi) {
    xb = b.hi;
    vb = b.cost_hi;
  }
  if (!(xb - xa > 0)) return x - xa < xb - x ? va : vb;  // the lines meet inside one cell
  const double w = std::min(std::max((x - xa) / (xb - xa), 0.0), 1.0);
  return va + w * (vb - va);
}

/// True when x lies between the lines (with the rounding slack).
inline bool between(const BoundaryLine& b, double x, double slack) noexcept {
  return !b.empty && x >= b.lo - slack && x <= b.hi + slack;
}

/// A bound on the probes of the search that inverts the dynamics (line_edge needs at most 7
/// more than bisection's 40); the interval stops shrinking at `boundary_tolerance` x the span.
inline constexpr int boundary_iterations = 60;
inline constexpr double boundary_tolerance = 1e-12;

/// One probe of a line search at a state x: whether x lies on the near side of the line
/// (`left`), whether the step from x reaches between the next stage's lines, and the signed
/// distance of its next state beyond the line it has to cross (finite only where the step is
/// feasible and finite; its sign is then `left`'s: negative or zero on the near side).
struct LineProbe {
  bool left = false, reaches = false;
  double gap = std::numeric_limits<double>::quiet_NaN();
};

/// A bracket of a line: `a` on the near side (pa.left), `b` beyond it (!pb.left).
struct LineBracket {
  double a, b;
  LineProbe pa, pb;
};

/// Shrinks a bracket of a line to `tol` or less. `left` is monotone in x (true, then false)
/// and decides each probe's side alone, so the bracket stays exact; the gaps only propose
/// where to probe: an Illinois (modified regula falsi) point, which for dynamics smooth in x
/// closes in on the line in a handful of probes, kept within the ITP method's distance of the
/// middle (Oliveira & Takahashi 2021, with n0 = 6), which bounds the probes to 7 over bisection
/// (40 from a span to 1e-12 of it) whatever the gaps do. Without a finite gap at both ends (an
/// infeasible end) the probe is the middle.
template <class Probe>
LineBracket line_edge(const Probe& probe, LineBracket k, double tol) {
  const double w0 = k.b - k.a;
  if (!(w0 > tol)) return k;
  const int n_max = static_cast<int>(std::ceil(std::log2(w0 / tol))) + 6;
  double r_scale = 0.5 * tol * std::ldexp(1.0, n_max);  // the ITP bound: eps 2^(n_max - j)
  double ga = k.pa.gap, gb = k.pb.gap;  // the gaps the secant uses (Illinois halves a stale one)
  int last = 0;                         // -1: a moved in the previous probe, +1: b did
  for (int j = 0; j < boundary_iterations && k.b - k.a > tol; ++j, r_scale *= 0.5) {
    const double w = k.b - k.a, mid = 0.5 * (k.a + k.b);
    double x = mid;
    if (std::isfinite(ga) && std::isfinite(gb) && ga <= 0.0 && gb >= 0.0 && gb > ga) {
      // the secant's root, at least a quarter of the tolerance inside the bracket (so that an
      // end at the line is passed and the bracket closes), then projected
      const double xs =
          std::min(std::max(k.a - ga * (w / (gb - ga)), k.a + 0.25 * tol), k.b - 0.25 * tol);
      const double r = std::max(r_scale - 0.5 * w, 0.0);
      x = std::min(std::max(xs, mid - r), mid + r);
    }
    const LineProbe p = probe(x);
    if (p.left) {
      k.a = x, k.pa = p, ga = p.gap;
      if (last < 0) gb *= 0.5;  // b stayed twice
      last = -1;
    } else {
      k.b = x, k.pb = p, gb = p.gap;
      if (last > 0) ga *= 0.5;
      last = 1;
    }
  }
  return k;
}

/// Pass 2 for the boundary-line method (scalar): admission, next states between the next
/// stage's lines, interpolation next to a line with the line's exact cost.
inline void boundary_pass2(const Axis& ax, const BoundaryLine& bl, const Admission<1>& admit,
                           double slack, const double* nx, const double* cost, const double* feas,
                           std::size_t len, const double* jn, double c, double* bJ, double* aJ,
                           double* okv, double* nfv) {
  for (std::size_t t = 0; t < len; ++t) {
    StepResult<1> r{{nx[t]}, cost[t], feas[t] != 0.0};
    const ArcVerdict v = admit(r);
    nfv[t] = v == ArcVerdict::bad ? 1.0 : 0.0;
    const bool ok = v == ArcVerdict::admissible && between(bl, r.next[0], slack);
    okv[t] = ok ? 1.0 : 0.0;
    if (!ok) continue;
    const double j =
        cost[t] + boundary_interp(ax, jn, bl, std::min(std::max(r.next[0], bl.lo), bl.hi));
    if (j < bJ[t]) {
      bJ[t] = j;
      aJ[t] = c;
    }
  }
}

/// The next stage's table `J` with its lines folded in, for the vector kernels (which
/// interpolate on the plain grid): in the cell that holds a line, the grid value beyond the line
/// is replaced by the extrapolation of the segment between the line (its exact cost) and the
/// cell's other end, so that ordinary interpolation between the lines equals boundary_interp.
/// False where that would not be exact to rounding (a line within 1/1000 of a cell of a grid
/// point or of the other line): the stage then runs the scalar pass 2.
inline bool fold_lines(const Axis& ax, const BoundaryLine& bl, const std::vector<double>& J,
                       std::vector<double>& out) {
  out.assign(J.begin(), J.end());
  if (bl.empty) return true;  // the kernel's bounds (empty) reject every arc
  constexpr double min_share = 1e-3;
  const std::size_t a = ax.locate(bl.lo).index, b = ax.locate(bl.hi).index;
  const bool at_lo = ax[a]<bl.lo, at_hi = ax[b + 1]> bl.hi;  // boundary_interp's tests
  const double ha = ax[a + 1] - ax[a], hb = ax[b + 1] - ax[b];
  if (a == b && at_lo && at_hi) {  // both lines in one cell: the segment between them
    if (!(bl.hi - bl.lo >= min_share * ha)) return false;
    const double slope = (bl.cost_hi - bl.cost_lo) / (bl.hi - bl.lo);
    out[a] = bl.cost_lo + (ax[a] - bl.lo) * slope;
    out[a + 1] = bl.cost_lo + (ax[a + 1] - bl.lo) * slope;
    return true;
  }
  if (at_lo) {
    const double d = ax[a + 1] - bl.lo;
    if (!(d >= min_share * ha)) return false;
    out[a] = J[a + 1] + (bl.cost_lo - J[a + 1]) * (ha / d);
  }
  if (at_hi) {
    const double d = bl.hi - ax[b];
    if (!(d >= min_share * hb)) return false;
    out[b + 1] = J[b] + (bl.cost_hi - J[b]) * (hb / d);
  }
  return true;
}

/// Where an arc goes: feasible and finite (or not), and whether it lands between the next
/// stage's lines.
struct LineArc {
  bool feasible, finite, reaches;  // finite: feasible with a finite cost and next state
  double next, cost;
};

/// One control's lines at a stage (NaN: none), and a state it reaches the next lines from that
/// the search does not see (NaN: none; boundary_stage then refuses the problem).
struct ControlLines {
  double lo, hi, broken;
};

/// The lines of one control: `go(x)` is its arc from x (a LineArc), [lo, hi] the stage's bounds,
/// `next` the next stage's lines, `tol` the search's tolerance.
template <class Go>
ControlLines control_lines(const Go& go, const BoundaryLine& next, const Axis& ax, double lo,
                           double hi, double slack, double tol) {
  const double none = std::numeric_limits<double>::quiet_NaN();
  ControlLines out{none, none, none};
  // Along x the step first undershoots the lower line, then reaches, then overshoots the upper
  // one: "too low" (infeasible or undershooting) is monotone in x.
  // lower line: the smallest x that is not "too low" (infeasible, or below the next lower
  // line); the gap is the next state's distance above that line
  const auto below = [&](double x) {
    const LineArc g = go(x);
    return LineProbe{!g.reaches && (!g.feasible || !(g.next > next.hi + slack)), g.reaches,
                     g.finite ? g.next - (next.lo - slack) : none};
  };
  LineBracket k{lo, hi, below(lo), {}};
  if (!k.pa.left) {
    if (k.pa.reaches) out.lo = lo;
  } else if ((k.pb = below(hi)).left) {
    // this control cannot reach from anywhere in the box, if "too low" is monotone; where it
    // holds at both ends for another reason (a control infeasible above some state, as a
    // derating makes it), the search would drop the control silently (a trial's lines came
    // out 2 cells too high, its cost 3 % above the optimum, `optimal`): grid points tell
    // where it is feasible at lo and not at hi: the state its feasibility ends at (by
    // bisection), just below it; and 16 grid points
    if (go(lo).feasible && !go(hi).feasible) {
      double a = lo, b = hi;
      for (int j = 0; j < boundary_iterations && b - a > tol; ++j) {
        const double m = 0.5 * (a + b);
        (go(m).feasible ? a : b) = m;
      }
      if (a > lo && go(a).reaches) out.broken = a;
    }
    constexpr std::size_t samples = 16;
    const std::size_t n = ax.size();
    for (std::size_t j = 0; j < samples && n > 0 && std::isnan(out.broken); ++j) {
      const double x = ax[j * (n - 1) / (samples - 1)];
      if (x > lo && x < hi && go(x).reaches) out.broken = x;
    }
    return out;
  } else {
    k = line_edge(below, k, tol);
    if (k.pb.reaches) out.lo = k.b;
  }
  // upper line: the largest x that is not "too high" (infeasible above the states it reaches
  // from, or above the next upper line); the gap is the next state's distance above the next
  // upper line. Infeasible below its lower line is not "too high": a trial's discharge limit
  // near empty (u < 0 infeasible at x < 0.15) made the search drop the control at the box's
  // lower end, the upper line fell to the target's edge and the cost came out twice the
  // optimum, `optimal`.
  const double from = out.lo;  // NaN: it reaches from nowhere below (x < NaN is false)
  const auto not_above = [&](double x) {
    const LineArc g = go(x);
    return LineProbe{g.reaches || (g.feasible ? g.next < next.lo - slack : x < from), g.reaches,
                     g.finite ? g.next - (next.hi + slack) : none};
  };
  k = LineBracket{lo, hi, {}, not_above(hi)};
  if (k.pb.left) {
    if (k.pb.reaches) out.hi = hi;
  } else if ((k.pa = not_above(lo)).left) {
    k = line_edge(not_above, k, tol);
    if (k.pa.reaches) out.hi = k.a;
  }
  return out;
}

/// The refusal of a control that reaches the next lines from x = `from` but not from either
/// end [lo, hi] of stage k's bounds (where it does `at_lo`, `at_hi`): the line search cannot
/// follow it.
template <class M>
[[noreturn]] void refuse_broken_control(const Problem<M>& p, std::size_t k, std::size_t c,
                                        double from, double lo, double hi, const LineArc& at_lo,
                                        const LineArc& at_hi) {
  const auto why = [](const LineArc& g) {
    return std::string(g.feasible ? "lands below the next lower line" : "is infeasible");
  };
  throw InvalidInput(
      "dpems: boundary line, stage " + std::to_string(k) +
      ": expected each control's arcs to miss the next stage's lines below its line only "
      "(infeasible, or short of the next lower line), got control " +
      std::to_string(c) + " (u = " + vec_str(p.controls.control(c).data(), M::control_dim) +
      "), which reaches them from x = " + num(from) +
      " but not from either end of the stage's "
      "bounds: at " +
      num(lo) + " it " + why(at_lo) + ", at " + num(hi) + " it " + why(at_hi) +
      ". The line search would drop it and the lines come out too narrow (a cost above the "
      "optimum, or a reachable target called unreachable). Hint: where feasibility depends on "
      "the state this way (a derating, a current limit), use FinalStateMethod::level_set or "
      "FinalStateMethod::penalty");
}

/// Lines of stage k from those of stage k+1 (`cost_next`: the stage-(k+1) cost-to-go table).
/// `prepared`: the controls' prepared parts of this stage (split forms), or nullptr. `run(n, f)`
/// calls f(0) ... f(n-1), in any order and on any thread (the search per control is independent;
/// the result does not depend on the order).
template <class M, class Run>
BoundaryLine boundary_stage(const Problem<M>& p, ModelForm form, std::size_t k,
                            const BoundaryLine& next, const std::vector<double>& cost_next,
                            double slack, const PreparedT<M>* prepared, Run&& run) {
  const Axis& ax = p.states.axis(0);
  const Box<1> box = p.bounds_at(k);
  const Stage st = p.stage(k);
  const typename M::Exogenous& w = p.exogenous[k];
  BoundaryLine out;
  out.empty = true;
  if (next.empty) return out;
  const auto go = [&](double x, std::size_t c) {
    const auto u = p.controls.control(c);
    const StepResult<1> r = prepared ? evaluate_prepared(p.model, form, {x}, u, w, st, prepared[c])
                                     : evaluate_arc(p.model, form, {x}, u, w, st);
    const bool f = r.feasible && std::isfinite(r.cost) && std::isfinite(r.next[0]);
    return LineArc{r.feasible, f, f && between(next, r.next[0], slack), r.next[0], r.cost};
  };
  const double lo = box.lo[0], hi = box.hi[0];
  const double tol = boundary_tolerance * (ax.hi() - ax.lo());
  const std::size_t C = p.controls.size();
  std::vector<ControlLines> lines(C);
  run(C, [&](std::size_t c) {
    lines[c] = control_lines([&](double x) { return go(x, c); }, next, ax, lo, hi, slack, tol);
  });
  for (std::size_t c = 0; c < C; ++c)
    if (!std::isnan(lines[c].broken))
      refuse_broken_control(p, k, c, lines[c].broken, lo, hi, go(lo, c), go(hi, c));
  double best_lo = std::numeric_limits<double>::infinity(), best_hi = -best_lo;
  for (const ControlLines& l : lines) {
    if (l.lo < best_lo) best_lo = l.lo;  // (NaN compares false)
    if (l.hi > best_hi) best_hi = l.hi;
  }
  if (!(best_lo <= best_hi)) return out;
  out.empty = false;
  out.lo = best_lo;
  out.hi = best_hi;
  // the optimal cost-to-go and control at each line, over the controls that reach from it
  const auto best_at = [&](double x, double& J, std::uint32_t& arg) {
    J = std::numeric_limits<double>::infinity();
    for (std::size_t c = 0; c < C; ++c) {
      const LineArc g = go(x, c);
      if (!g.reaches) continue;
      const double nx = std::min(std::max(g.next, next.lo), next.hi);
      const double v = g.cost + boundary_interp(ax, cost_next.data(), next, nx);
      if (v < J) {
        J = v;
        arg = static_cast<std::uint32_t>(c);
      }
    }
  };
  best_at(out.lo, out.cost_lo, out.control_lo);
  best_at(out.hi, out.cost_hi, out.control_hi);
  return out;
}

template <std::size_t N>
requires(N == 1) struct BoundaryLineMethod {
  static constexpr FinalStateMethod id = FinalStateMethod::boundary_line;
  static constexpr bool level = false;
  MethodSetting<1> s;
  std::vector<BoundaryLine>* lines = nullptr;  ///< stage 0..N (the backward result's)

  /// Stage N: the lines are the target band within the final bounds; the grid points inside
  /// it carry the terminal cost.
  template <class M>
  void start(const Problem<M>& p) {
    BoundaryLine b;
    const Box<1> bN = p.bounds_at(p.stages());
    b.lo = std::max(bN.lo[0], s.band.lo[0]);
    b.hi = std::min(bN.hi[0], s.band.hi[0]);
    b.empty = !(b.lo <= b.hi);
    if constexpr (HasTerminalCost<M>) {
      b.cost_lo = static_cast<double>(p.model.terminal_cost({b.lo}));
      b.cost_hi = static_cast<double>(p.model.terminal_cost({b.hi}));
    }
    lines->assign(p.stages() + 1, {});
    lines->back() = b;
  }
  void terminal(const State<1>& x, double tc, bool in_bounds, double& J, double& L) const {
    J = (in_bounds && in_target(s, x)) ? std::min(tc, s.inf_cost) : s.inf_cost;
    L = 0.0;
  }
  /// Before stage k's pass: its lines, from those of k+1 and the stage-(k+1) table.
  template <class M, class Run>
  void begin_stage(const Problem<M>& p, ModelForm form, std::size_t k,
                   const std::vector<double>& cost_next, const PreparedT<M>* prepared, Run&& run) {
    (*lines)[k] = boundary_stage(p, form, k, (*lines)[k + 1], cost_next, s.slack[0], prepared, run);
  }
  bool reached(double J, double) const noexcept { return J < s.inf_cost; }
  /// Outside the lines nothing reaches the target (the control index stays the best effort).
  Choice choose(const Minima& m, std::size_t k, double x) const noexcept {
    Choice ch = m.pick(s.inf_cost);
    if (!between((*lines)[k], x, s.slack[0])) ch.J = s.inf_cost;
    return ch;
  }

  // forward pass
  template <std::size_t Mc>
  bool start_reachable(const BackwardResult<1, Mc>& b, const State<1>& x0) const {
    return between(b.boundary[0], x0[0], s.slack[0]);
  }
  /// Policy-based forward: 1 between the next stage's lines, minus the distance to them
  /// outside (the best effort heads for the lines).
  template <std::size_t Mc>
  double score(const BackwardResult<1, Mc>& b, std::size_t k1, const State<1>& next) const {
    const BoundaryLine& bl = b.boundary[k1];
    if (bl.empty) return -std::numeric_limits<double>::infinity();
    if (between(bl, next[0], s.slack[0])) return 1.0;
    return -std::max(bl.lo - next[0], next[0] - bl.hi);
  }
  /// At or beyond a line the line's own control comes first (Sundström et al.).
  template <std::size_t Mc>
  void add_candidates(const BackwardResult<1, Mc>& b, std::size_t k, const State<1>& x,
                      std::vector<Control<Mc>>& cands) const {
    const BoundaryLine& bl = b.boundary[k];
    if (bl.empty) return;
    const auto ulo = b.controls.control(bl.control_lo), uhi = b.controls.control(bl.control_hi);
    if (x[0] <= bl.lo + s.slack[0]) cands.insert(cands.begin(), ulo);
    if (x[0] >= bl.hi - s.slack[0]) cands.insert(cands.begin(), uhi);
    cands.push_back(ulo);
    cands.push_back(uhi);
  }
  template <std::size_t Mc>
  void offer(const BackwardResult<1, Mc>& b, std::size_t k1, const State<1>& next, double cost,
             double c, Minima& m) const {
    const BoundaryLine& bl = b.boundary[k1];
    if (!between(bl, next[0], s.slack[0])) return;
    const double v = std::min(std::max(next[0], bl.lo), bl.hi);
    m.offer(cost + boundary_interp(b.states.axis(0), b.cost[k1].data(), bl, v), c);
  }
};

}  // namespace dpems::detail
