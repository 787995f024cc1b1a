#pragma once
/// \file detail/forward_pass.hpp
/// The forward simulation of one final-state method from x0 over a backward result: at each
/// stage the control comes from the stored control map (policy) or from re-minimising stage
/// cost + next cost-to-go (value); every arc goes through the one arc evaluation and admission.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "dpems/concepts.hpp"
#include "dpems/detail/admission.hpp"
#include "dpems/detail/backward_pass.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/detail/methods/common.hpp"
#include "dpems/interpolation.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"
#include "dpems/solution.hpp"

namespace dpems::detail {

/// Fills signal names and sizes for a trajectory of K stages.
template <class M>
void init_signals(SolutionOf<M>& s, std::size_t K) {
  if constexpr (HasSignals<M>) {
    for (const auto& n : M::signal_names) s.signal_names.emplace_back(n);
    s.signals.assign(M::signal_names.size(), std::vector<double>(K, 0.0));
  } else {
    (void)s, (void)K;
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

/// Sum of the stage costs plus the terminal cost at the final state x; a non-finite terminal
/// cost (x may lie off the grid, where the backward pass never evaluated it) or a sum that
/// overflows is an error, never a silent NaN or infinity.
template <class M>
double total_cost(const M& m, const std::vector<double>& stage_costs,
                  const State<M::state_dim>& x) {
  double total = 0.0;
  for (double c : stage_costs) total += c;
  if constexpr (HasTerminalCost<M>) {
    const double tc = static_cast<double>(m.terminal_cost(x));
    if (!std::isfinite(tc))
      throw RuntimeFailure(message("terminal_cost at the final state " + state_str(x),
                                   "a finite terminal cost", num(tc),
                                   "return a finite value on the whole state range, also "
                                   "between and beyond the grid points"));
    total += tc;
  }
  if (!std::isfinite(total))
    throw RuntimeFailure(message("total cost", "a finite sum of the stage costs", num(total),
                                 "the stage costs overflow a double: scale them down"));
  return total;
}

/// Policy-based candidates at (k, x), best first: the stored controls of the corners blended
/// (over the reachable corners when any is; nearest corner on discrete axes), exactly the
/// corners' control when they all hold the same one; then each corner's own control by
/// decreasing weight.
template <std::size_t N, std::size_t Mc>
std::vector<Control<Mc>> policy_candidates(const BackwardResult<N, Mc>& b, std::size_t k,
                                           const State<N>& x) {
  constexpr std::size_t corners = std::size_t{1} << N;
  const Stencil<N> st = stencil(b.states, x);
  std::array<double, corners> wt{};
  std::array<std::uint32_t, corners> idx{};
  std::array<bool, corners> reach{};
  bool any_reach = false;
  for (std::size_t corner = 0; corner < corners; ++corner) {
    const auto [w, o] = corner_of(b.states, st, corner);
    wt[corner] = w;
    idx[corner] = b.control_index(k, o);
    reach[corner] = b.reachable(k, o);
    any_reach = any_reach || (w > 0 && reach[corner]);
  }
  double sum = 0.0;
  std::array<std::size_t, corners> order{};
  for (std::size_t corner = 0; corner < corners; ++corner) {
    if (any_reach && !reach[corner]) wt[corner] = 0.0;
    order[corner] = corner;
    sum += wt[corner];
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t l, std::size_t r) { return wt[l] > wt[r]; });
  const Control<Mc> uh = b.controls.control(idx[order[0]]);
  bool same = true;
  for (std::size_t corner = 0; corner < corners; ++corner)
    same = same && (!(wt[corner] > 0.0) || idx[corner] == idx[order[0]]);
  Control<Mc> u{};
  if (same || !(sum > 0)) {
    u = uh;
  } else {
    for (std::size_t corner = 0; corner < corners; ++corner) {
      if (!(wt[corner] > 0.0)) continue;
      const Control<Mc> uc = b.controls.control(idx[corner]);
      for (std::size_t d = 0; d < Mc; ++d) u[d] += wt[corner] / sum * uc[d];
    }
    for (std::size_t d = 0; d < Mc; ++d)
      if (b.controls.is_discrete(d)) u[d] = uh[d];
  }
  std::vector<Control<Mc>> out;
  out.reserve(corners + 3);
  out.push_back(u);
  for (std::size_t i = 0; i < corners; ++i)
    if (wt[order[i]] > 0.0 || (i == 0 && !(sum > 0)))
      out.push_back(b.controls.control(idx[order[i]]));
  return out;
}

template <class M, class Method>
class ForwardPass {
  static constexpr std::size_t N = M::state_dim, Mc = M::control_dim;

 public:
  ForwardPass(const Problem<M>& p, const BackwardOf<M>& b, const Options& opt, Method m)
      : p_(p),
        b_(b),
        opt_(opt),
        m_(m),
        form_(form_for<M>(opt)),
        value_(opt.forward == ForwardMode::value ||
               (opt.forward == ForwardMode::automatic && b.has_cost_tables())) {}

  SolutionOf<M> run(const State<N>& x0) {
    SolutionOf<M> s;
    s.diagnostics = b_.diagnostics;
    s.diagnostics.forward_mode = value_ ? ForwardMode::value : ForwardMode::policy;
    init_signals<M>(s, K());
    if (!inside(x0, p_.bounds_at(0), m_.s.slack)) {
      s.status = Status::infeasible_start;
      const Box<N> b0 = p_.bounds_at(0);
      std::string where;
      for (std::size_t d = 0; d < N; ++d)
        if (!(x0[d] >= b0.lo[d] && x0[d] <= b0.hi[d]))
          where += (where.empty() ? "" : "; ") + std::string("state ") + std::to_string(d) + " " +
                   num(x0[d]) + " outside [" + num(b0.lo[d]) + ", " + num(b0.hi[d]) + "]";
      s.message =
          std::string("x0 = ") + state_str(x0) +
          " violates the state bounds of stage 0 (Problem::bounds within the grid): " + where +
          ". Hint: start inside the bounds, or widen the stage-0 bounds";
      s.signals.assign(s.signals.size(), {});
      return s;
    }
    const bool reachable = m_.start_reachable(b_, x0);
    // (only where every corner of x0's cell reaches the target: elsewhere the value would mix
    // in the infeasible cost)
    if (b_.cost0.size() == b_.states.size() && reach_score(b_, 0, x0) == 1.0)
      s.diagnostics.start_cost = interpolate(b_.states, b_.cost0.data(), x0);
    simulate_from(x0, s);
    if (reachable) {
      if (!note_clipped_path(s)) note_grid_gap(s);
      note_widened_target(s);
      return s;
    }
    // The grid said "unreachable" (the interpolated level or cost at x0), but a simulated
    // trajectory that meets every constraint is a proof of the opposite (the level set diffuses
    // under interpolation): it is reported, not discarded, and not called optimal, as the
    // backward pass chose its controls for reaching the target rather than for the cost.
    if (s.status == Status::optimal) {
      s.status = Status::suboptimal;
      s.message =
          "the trajectory meets every constraint and ends inside the target, but the grid saw "
          "no path from x0 = " +
          state_str(x0) +
          " to the target, so the controls were chosen to reach it, not for the least cost: "
          "the cost " +
          num(s.total_cost) +
          " is an upper bound and can be far above the optimum. Hint: " + suboptimal_hint(s);
      return s;
    }
    return unreachable(x0, s);
  }

 private:
  std::size_t K() const noexcept { return p_.stages(); }
  bool value_at(std::size_t k) const noexcept {
    return value_ || (opt_.forward == ForwardMode::automatic && b_.has_cost_table(k + 1));
  }

  /// The arc (x, u) at stage k and its verdict; a non-finite feasible result is a model bug.
  bool try_arc(std::size_t k, const State<N>& x, const Control<Mc>& u, StepResult<N>& r) const {
    const Stage st = p_.stage(k);
    r = evaluate_arc(p_.model, form_, x, u, p_.exogenous[k], st);
    if (admit_stage_ != k) admit_ = admission_into(p_, k, opt_.out_of_grid), admit_stage_ = k;
    const ArcVerdict v = admit_(r);
    if (v == ArcVerdict::bad)
      fail_non_finite(std::string("model step at stage ") + std::to_string(k) + ", state " +
                          state_str(x) + ", control " + vec_str(u.data(), Mc),
                      r.cost, state_str(r.next));
    return v == ArcVerdict::admissible;
  }

  /// Value-based: the control minimising stage cost + J_{k+1}, chosen as the backward pass
  /// chooses (the method's offer and pick).
  bool value_choice(std::size_t k, const State<N>& x, Control<Mc>& u, StepResult<N>& res) const {
    Minima mn;
    for (std::size_t c = 0; c < p_.controls.size(); ++c) {
      StepResult<N> r;
      if (!try_arc(k, x, p_.controls.control(c), r)) continue;
      m_.offer(b_, k + 1, r.next, r.cost, static_cast<double>(c), mn);
    }
    if (!mn.any()) return false;
    u = p_.controls.control(mn.best());
    return try_arc(k, x, u, res);
  }

  /// Policy-based: the blended control, then the corners' own; the candidate that keeps the
  /// target most reachable wins (the first that keeps it fully).
  bool policy_choice(std::size_t k, const State<N>& x, Control<Mc>& u, StepResult<N>& res) const {
    std::vector<Control<Mc>> cands = policy_candidates(b_, k, x);
    if constexpr (requires { m_.add_candidates(b_, k, x, cands); })
      m_.add_candidates(b_, k, x, cands);
    const double score = best_of(k, x, cands, u, res);
    if (score < 1.0) project(k, x, cands.front(), score, u, res);
    return score > -std::numeric_limits<double>::infinity();
  }

  /// Where no candidate keeps the target fully reachable (the path is at the border of the
  /// reachable set, where interpolated control maps drift out of it): the control of the grid
  /// nearest to the policy's among those that keep it most reachable, if that is more than the
  /// candidates managed.
  void project(std::size_t k, const State<N>& x, const Control<Mc>& policy, double score,
               Control<Mc>& u, StepResult<N>& res) const {
    double best = score, dist = std::numeric_limits<double>::infinity();
    for (std::size_t c = 0; c < p_.controls.size(); ++c) {
      const Control<Mc> cand = p_.controls.control(c);
      StepResult<N> r;
      if (!try_arc(k, x, cand, r)) continue;
      const double sc = m_.score(b_, k + 1, r.next);
      double d = 0.0;
      for (std::size_t i = 0; i < Mc; ++i) d += (cand[i] - policy[i]) * (cand[i] - policy[i]);
      if (sc > best || (sc == best && sc > score && d < dist)) {
        best = sc, dist = d, u = cand, res = r;
      }
    }
  }

  /// Best effort where neither choice has an admissible control: every control of the grid,
  /// scored by the method (the path heads for the reachable set and breaks only where no
  /// control is admissible).
  bool best_effort(std::size_t k, const State<N>& x, Control<Mc>& u, StepResult<N>& res) const {
    std::vector<Control<Mc>> all(p_.controls.size());
    for (std::size_t c = 0; c < all.size(); ++c) all[c] = p_.controls.control(c);
    return best_of(k, x, all, u, res) > -std::numeric_limits<double>::infinity();
  }

  /// The first candidate that keeps the target fully reachable, else the most reachable one;
  /// returns its score (-inf: no candidate is admissible).
  double best_of(std::size_t k, const State<N>& x, const std::vector<Control<Mc>>& cands,
                 Control<Mc>& u, StepResult<N>& res) const {
    constexpr double none = -std::numeric_limits<double>::infinity();
    double best = none;
    bool ok = false;
    for (const Control<Mc>& cand : cands) {
      StepResult<N> r;
      if (!try_arc(k, x, cand, r)) continue;
      const double score = m_.score(b_, k + 1, r.next);
      if (!ok || score > best) {
        best = score;
        u = cand;
        res = r;
        ok = true;
      }
      if (score >= 1.0) break;
    }
    if (!ok) return none;
    return std::max(best, std::numeric_limits<double>::lowest());
  }

  void simulate_from(const State<N>& x0, SolutionOf<M>& s) {
    s.states.reserve(K() + 1);
    s.controls.reserve(K());
    s.stage_costs.reserve(K());
    s.states.push_back(x0);
    State<N> x = x0;
    for (std::size_t k = 0; k < K(); ++k) {
      Control<Mc> u{};
      StepResult<N> res;
      const bool value = value_at(k);
      if (value) ++s.diagnostics.value_forward_stages;
      if (!(value ? value_choice(k, x, u, res) : policy_choice(k, x, u, res)) &&
          !best_effort(k, x, u, res)) {
        s.status = Status::trajectory_infeasible;
        s.lost_at_stage = k;
        s.message = std::string("no admissible control at stage ") + std::to_string(k) +
                    ", state " + state_str(x);
        s.total_cost = std::numeric_limits<double>::infinity();
        return;
      }
      record_signals(s, p_.model, k, x, u, p_.exogenous[k], p_.stage(k));
      s.controls.push_back(u);
      s.stage_costs.push_back(res.cost);
      x = res.next;
      s.states.push_back(x);
    }
    s.total_cost = total_cost(p_.model, s.stage_costs, x);
    if (in_target(m_.s, x)) {
      s.status = Status::optimal;
      s.message = "optimal";
    } else {
      s.status = Status::target_missed;
      s.lost_at_stage = K();
      s.message = std::string("the trajectory ends at ") + state_str(x) +
                  ", outside the target (by more than the target tolerance)";
      // a penalty below what reaching the target costs makes missing it the optimum (a
      // trial's infeasible_cost 0.5 ended at SOC 0.024 with the bare message)
      if constexpr (Method::id == FinalStateMethod::penalty)
        s.message +=
            ". Hint: with the penalty method a path that misses the target pays "
            "infeasible_cost (" +
            num(m_.s.inf_cost) +
            ") at its end; where reaching the target costs more than that, missing it "
            "is cheaper: raise Options::infeasible_cost (0 picks one from the "
            "problem) or use FinalStateMethod::level_set";
    }
  }

  /// Where the target is narrowest for the grid, in cells: a finer grid there (or, with one
  /// state, the boundary line) lets the backward pass see the target from x0.
  std::string narrow_target_hint() const {
    std::size_t dmin = 0;
    double cmin = std::numeric_limits<double>::infinity();
    for (std::size_t d = 0; d < N; ++d) {
      const double cells = target_cells(p_.states.axis(d), p_.target.lo[d], p_.target.hi[d]);
      if (cells < cmin) cmin = cells, dmin = d;
    }
    const std::string c = num(cmin);
    const std::string d = std::to_string(dmin);
    std::string h;
    if (cmin < 1 - 1e-9) {
      // (a point target stays 0 cells wide at any grid: the engine widens a target narrower
      // than a cell to the cell around its centre, target_band, and more points only narrow it)
      const Box<N> band = target_band(p_.target, p_.states);
      h = "the target is narrower than one grid cell in state " + d + " (" + c +
          " cells), so the grid widens it to the cell around its centre, [" + num(band.lo[dmin]) +
          ", " + num(band.hi[dmin]) +
          "], too narrow for this grid to see from x0: give the target a band several cells "
          "wide";
    } else {
      h = "the target is " + c + (c == "1" ? " grid cell" : " grid cells") + " wide in state " + d +
          ": more grid points there make it wider in cells";
    }
    if constexpr (N == 1) h += " (or use FinalStateMethod::boundary_line)";
    return h;
  }

  /// No fabricated trajectory from an x0 that cannot reach the target: where the best-effort
  /// path broke or ended, and nothing else.
  SolutionOf<M> unreachable(const State<N>& x0, const SolutionOf<M>& tried) const {
    SolutionOf<M> s;
    s.diagnostics = tried.diagnostics;
    s.status = Status::target_unreachable;
    const bool broke = tried.status == Status::trajectory_infeasible;
    s.lost_at_stage = broke ? tried.lost_at_stage : K();
    // before a stage that no path passes, every point is unreachable alike and where the
    // best-effort path breaks is arbitrary (a trial: stage 14 on one kernel, 50 on another,
    // for a NaN at stage 50)
    const std::size_t dead = last_dead_stage();
    const std::string says_little =
        broke && dead < K() && tried.lost_at_stage < dead
            ? ", which says little: no path passes stage " + std::to_string(dead)
            : "";
    // (no target: the default box; a trial's model infeasible everywhere was told about the
    // target and the level set's marker)
    bool target = false;
    for (std::size_t d = 0; d < N; ++d)
      target = target || std::isfinite(p_.target.lo[d]) || std::isfinite(p_.target.hi[d]);
    s.message = (target ? std::string("the final-state target cannot be reached from x0 = ")
                        : std::string("no path from x0 = ")) +
                state_str(x0) + (target ? "" : " lasts to the end of the horizon") +
                " (the best-effort path " +
                (broke ? "breaks at stage " + std::to_string(tried.lost_at_stage) + says_little
                       : "ends at " + state_str(tried.states.back())) +
                "). Hint: ";
    // a stage no path passes, or x0 without an admissible control, is the whole story: no
    // target, grid or method lets a path through
    if (dead < K())
      s.message += dead_stage_note();
    else if (broke && tried.lost_at_stage == 0)
      s.message +=
          "no control is admissible at x0 itself: every one is infeasible there, vetoed or "
          "leaves the grid or the bounds of stage 1. Look at the model at x0 and at the "
          "exogenous input of stage 0 (or start elsewhere)";
    else
      s.message += reach_note(x0) + marker_then(x0) + unreachable_hint();
    init_signals<M>(s, 0);
    return s;
  }

  /// An optimum whose cost reaches the infeasible cost, at which the penalty and boundary-line
  /// methods clip the cost-to-go: the grid saw this path no cheaper than an infeasible one (a
  /// trial's explicit infeasible_cost of 0.15 below its 0.18 optimum gave 0.196, `optimal`, and a
  /// message that blamed the grid). Suboptimal, and said so; true when it was.
  bool note_clipped_path(SolutionOf<M>& s) const {
    if constexpr (Method::id == FinalStateMethod::level_set) {
      (void)s;
      return false;
    } else {
      if (s.status != Status::optimal || !(s.total_cost >= m_.s.inf_cost)) return false;
      s.status = Status::suboptimal;
      s.message =
          "the trajectory meets every constraint and ends inside the target, but its cost " +
          num(s.total_cost, 6) + " is at or above the infeasible cost " + num(m_.s.inf_cost) +
          ", at which the " +
          (Method::id == FinalStateMethod::penalty ? "penalty" : "boundary-line") +
          " method clips the cost-to-go: the grid could not tell such paths from infeasible "
          "ones, so the controls can be far from the least cost. Hint: " +
          raise_infeasible_hint(s.total_cost);
      return true;
    }
  }

  /// How to raise an infeasible cost below a path's `cost`: the penalty's automatic one samples
  /// the stage costs at grid points only (the other methods' automatic one is 1e10).
  std::string raise_infeasible_hint(double cost) const {
    if (opt_.infeasible_cost > 0 || Method::id != FinalStateMethod::penalty)
      return "raise Options::infeasible_cost above every real total cost (0 sets it "
             "automatically)";
    return "the automatic infeasible cost bounds the costs at 32 grid points per stage, and "
           "this model's costs between grid points are higher: set Options::infeasible_cost "
           "above every real total cost, e.g. " +
           num(10 * cost, 3);
  }

  /// An optimum whose cost departs from the cost-to-go the grid gave x0 by more than 3 %: the
  /// grid is coarse for the problem (a trial's level set on 36 x 29 points: 8 % apart, and 30 %
  /// above the exact optimum). The status stays optimal (on this grid); the message says so.
  void note_grid_gap(SolutionOf<M>& s) const {
    const double j0 = s.diagnostics.start_cost, c = s.total_cost;
    if (s.status != Status::optimal || !std::isfinite(j0) || !std::isfinite(c)) return;
    // (a cost-to-go that mixes in the level set's or boundary line's infeasible marker)
    if (Method::id != FinalStateMethod::penalty && j0 >= 0.1 * b_.infeasible_cost) return;
    const double scale = std::max(std::abs(c), std::abs(j0));
    if (!(scale > 0) || !(std::abs(c - j0) > 0.03 * scale)) return;
    s.message = "optimal on this grid, but its cost " + num(c, 6) + " differs by " +
                num(100 * std::abs(c - j0) / scale, 2) +
                " % from the cost-to-go the grid gave x0 (" + num(j0, 6) +
                "): the grid is coarse for this problem, and the cost can be well above the "
                "true optimum (or below it, where the grid widened a narrow target to a cell). "
                "Hint: refine the grid (targets and bounds several cells wide) until the two "
                "agree";
  }

  /// An optimum that ends inside the band the grid used but outside the target as given, on an
  /// axis where the target is narrower than the grid cell at its centre (target_band widened
  /// it): optimal on this grid, and said so (a trial: SOC target [0.53, 0.57] on 11 points,
  /// widened to [0.525, 0.575]; the path ended at 0.5267 with the bare message "optimal",
  /// 6.4 % below the true optimum, which ends inside the target).
  void note_widened_target(SolutionOf<M>& s) const {
    if (s.status != Status::optimal || s.states.empty()) return;
    const State<N>& x = s.states.back();
    Box<N> given;  // the target within the grid box, as the grid would take it unwidened
    for (std::size_t d = 0; d < N; ++d) {
      given.lo[d] = std::max(p_.target.lo[d], p_.states.axis(d).lo());
      given.hi[d] = std::min(p_.target.hi[d], p_.states.axis(d).hi());
    }
    if (target_level(x, given, p_.states) <= m_.s.tolerance) return;
    const Box<N>& band = m_.s.band;
    std::string where;
    for (std::size_t d = 0; d < N; ++d) {
      const bool widened = band.lo[d] < given.lo[d] || band.hi[d] > given.hi[d];
      if (!widened || (x[d] >= given.lo[d] && x[d] <= given.hi[d])) continue;
      const Axis& a = p_.states.axis(d);
      const double width = given.hi[d] - given.lo[d];
      where += (where.empty() ? "" : "; ") + std::string("in state ") + std::to_string(d) +
               " the target [" + num(given.lo[d]) + ", " + num(given.hi[d]) +
               "] is narrower than the grid cell at its centre, and the grid used that cell, [" +
               num(band.lo[d]) + ", " + num(band.hi[d]) + "], instead";
      // (a cell one target wide up to rounding is not widened; +inf for a point target)
      const double points = std::ceil((a.hi() - a.lo()) / width * (1 - 1e-9)) + 1;
      if (points < 1e9)
        where +=
            " (cells no wider than the target: " + std::to_string(static_cast<long long>(points)) +
            " points on a uniform axis of this range)";
    }
    if (where.empty()) return;
    s.message = (s.message == "optimal" ? std::string("optimal on this grid, but the trajectory")
                                        : s.message + ". The trajectory also") +
                " ends at " + state_str(x) + ", outside the target as given: " + where +
                ". The cost is that of reaching the wider band and can be below what the target "
                "as given costs. Hint: refine the grid there, or give the target a band at least "
                "one cell wide";
  }

  /// A penalty below the path's own cost hid the path from the grid; the level set's marker in
  /// x0's level; else the target's width.
  std::string suboptimal_hint(const SolutionOf<M>& s) const {
    if constexpr (Method::id == FinalStateMethod::penalty)
      if (s.total_cost >= m_.s.inf_cost)
        return "the penalty method's infeasible cost (" + num(m_.s.inf_cost) +
               ") is below this path's cost: " + raise_infeasible_hint(s.total_cost);
    if (std::string m = level_marker_note(s.states.front()); !m.empty()) return m;
    return narrow_target_hint();
  }

  /// level_marker_note(x0) leading the other hints, or nothing.
  std::string marker_then(const State<N>& x0) const {
    const std::string m = level_marker_note(x0);
    return m.empty() ? m : m + "; otherwise ";
  }

  /// The level set: where x0's level is no distance (those are at most 1 in normalised units)
  /// but the marker of points with no admissible control, blended in by interpolation and
  /// carried from stage to stage (a trial's drift towards a grid edge lost a reachable target
  /// so, and the hint blamed the target's width). Empty otherwise.
  std::string level_marker_note(const State<N>& x0) const {
    if constexpr (Method::id != FinalStateMethod::level_set) {
      (void)x0;
      return "";
    } else {
      if (b_.level0.size() != b_.states.size()) return "";
      const double l = interpolate(b_.states, b_.level0.data(), x0);
      if (!(l > 1.5) || !std::isfinite(l)) return "";
      return "x0's level is " + num(l, 3) +
             ", not a distance to the target (those are at most 1): it holds the marker " +
             num(b_.infeasible_cost) +
             " of grid points with no admissible control (every control infeasible, or leaving "
             "the grid or the bounds), which interpolation blends into their neighbours' levels "
             "stage by stage, so that points next to such dead ends count as outside even where "
             "a path exists (a state that drifts towards a grid edge makes them). Widen the grid "
             "or the bounds where the state leaves them, set Options::out_of_grid = "
             "OutOfGrid::clamp where leaving the grid is only the grid's matter (not where its "
             "edge is physical: a SOC held at the grid's edge gains or loses energy for "
             "nothing), or use FinalStateMethod::penalty, which keeps such paths";
    }
  }

  /// The last stage without any admissible arc at any grid point (K when there is none).
  std::size_t last_dead_stage() const {
    const std::vector<std::size_t>& arcs = b_.diagnostics.admissible_arcs;
    for (std::size_t k = arcs.size(); k-- > 0;)
      if (arcs[k] == 0) return k;
    return K();
  }

  /// The last stage without any admissible arc at any grid point: every path breaks there,
  /// whatever the grid (a trial's NaN in one stage's exogenous input made every arc of that
  /// stage infeasible, and the hint said to refine the grid). Empty where there is none.
  std::string dead_stage_note() const {
    const std::vector<std::size_t>& arcs = b_.diagnostics.admissible_arcs;
    const std::size_t last = last_dead_stage();
    if (last >= K()) return "";
    const auto dead = static_cast<std::size_t>(std::count(arcs.begin(), arcs.end(), 0));
    const std::string s = std::to_string(last), s1 = std::to_string(last + 1);
    return "at stage " + s + " no grid point has any admissible control" +
           // (the boundary line counts only arcs between the next stage's lines: before a
           // stage no path passes there are none, and those stages say nothing more)
           (dead > 1 && Method::id != FinalStateMethod::boundary_line
                ? " (nor at " + std::to_string(dead - 1) + " other stages)"
                : "") +
           " (Diagnostics::admissible_arcs): every arc there is infeasible, vetoed or leaves the "
           "grid or the bounds of stage " +
           s1 + ", so no path passes it. Look at the model and at the exogenous input of stage " +
           s +
           " (a NaN in it fails every comparison with it: a feasibility test on it is false); "
           "no target or method lets a path through it. Where the admissible states lie "
           "between grid points, a finer grid there finds them";
  }

  /// Stage 0's grid points that reach the target lie on one side of x0 in state 0 (a trial's
  /// unreachable target got grid advice first): their range, and x0's. Empty otherwise.
  std::string reach_note(const State<N>& x0) const {
    const auto& lo = b_.diagnostics.reachable_lo;
    const auto& hi = b_.diagnostics.reachable_hi;
    if (lo.empty() || hi.empty()) return "";
    if (std::isnan(lo[0])) return "no grid point of stage 0 reaches the target; if x0 should, ";
    if (x0[0] >= lo[0] && x0[0] <= hi[0]) return "";
    return "at stage 0 only grid points " + std::string(N == 1 ? "in [" : "with state 0 in [") +
           num(lo[0]) + ", " + num(hi[0]) + "] reach the target, and x0" +
           (N == 1 ? "" : "'s state 0") + " is " + num(x0[0]) + "; if x0 should reach it, ";
  }

  /// What to try when the grid saw no path: the penalty's cost may be too low (a path that
  /// costs more than it is dropped); any method can lose a path on a coarse grid.
  std::string unreachable_hint() const {
    const std::string grid =
        "a grid too coarse for the target and the bounds (their edges between grid points) can "
        "lose a path a finer one keeps: refine the grid there";
    if constexpr (Method::id == FinalStateMethod::penalty)
      return "the penalty method drops every path that costs more than the infeasible cost (" +
             num(m_.s.inf_cost) +
             (opt_.infeasible_cost > 0
                  ? "): raise Options::infeasible_cost above the cost of reaching the target (0 "
                    "sets it automatically); else "
                  : ", set automatically to twice an estimate of any path's cost): if reaching "
                    "the target costs more, set a larger Options::infeasible_cost; else ") +
             grid +
             "; if both fail, the target is out of reach (the penalty's best-effort path then "
             "says little: FinalStateMethod::level_set's ends as close to the target as the "
             "grid allows)";
    else if constexpr (Method::id == FinalStateMethod::level_set)
      return grid +
             ", or try FinalStateMethod::penalty with a large infeasible_cost (on a coarse "
             "grid it can keep a path that the level set loses); if a finer grid fails too, "
             "the target is out of reach";
    else
      return grid + "; if a finer grid fails too, the target is out of reach";
  }

  const Problem<M>& p_;
  const BackwardOf<M>& b_;
  const Options& opt_;
  Method m_;
  const ModelForm form_;
  const bool value_;
  // the admission rule of the current stage, made once per stage rather than once per arc
  mutable std::size_t admit_stage_ = std::numeric_limits<std::size_t>::max();
  mutable Admission<N> admit_{};
};

}  // namespace dpems::detail
