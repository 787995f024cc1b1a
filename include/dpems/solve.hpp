#pragma once
/// \file solve.hpp
/// The algorithms: `estimate_memory`, `backward` (the DP recursion), `forward` (simulation of the
/// optimal trajectory from any x0, reusing one backward pass), `solve` (both) and `simulate`
/// (apply a given control sequence). Each is a short driver; the work is in detail/
/// (docs/architecture.md).

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <string>
#include <vector>

#include "dpems/concepts.hpp"
#include "dpems/detail/admission.hpp"
#include "dpems/detail/backward_pass.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/detail/forward_pass.hpp"
#include "dpems/detail/memory.hpp"
#include "dpems/detail/methods/boundary_line.hpp"
#include "dpems/detail/methods/level_set.hpp"
#include "dpems/detail/methods/penalty.hpp"
#include "dpems/error.hpp"
#include "dpems/grid.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"
#include "dpems/solution.hpp"

namespace dpems {

/// Bytes a solve of `p` with `opt` will allocate, estimated before allocating anything.
template <class M>
MemoryEstimate estimate_memory(const Problem<M>& p, const Options& opt = {}) {
  return detail::estimate(p, opt);
}

namespace detail {

/// Validates a backward pass's problem and options and checks its memory estimate against the
/// limit, before anything large is allocated.
template <class M>
MemoryEstimate check_backward_inputs(const Problem<M>& p, const Options& opt) {
  p.validate();
  opt.validate();
  const std::size_t P = p.states.size(), C = p.controls.size();
  if (P >= std::numeric_limits<std::uint32_t>::max())
    fail_input("Problem::states", "fewer than 2^32 grid points", std::to_string(P),
               "use fewer state points (a table of this grid would need " +
                   std::to_string(P / (std::size_t{1} << 27)) + " GiB)");
  if (C > std::numeric_limits<std::uint32_t>::max())
    fail_input("Problem::controls", "at most 2^32 - 1 controls", std::to_string(C),
               "use fewer control points");
  if (opt.final_state == FinalStateMethod::boundary_line && M::state_dim != 1)
    fail_input("Options::final_state", "boundary_line only for one-state problems",
               std::to_string(M::state_dim) + " states",
               "use FinalStateMethod::level_set, which works for any number of states");
  (void)choose_kernel(p.states, opt,
                      fuses<M>(form_for<M>(opt)));  // an impossible Kernel::avx512 throws
  const MemoryEstimate mem = estimate(p, opt);
  const std::size_t limit = memory_limit(opt);
  if (limit && mem.total() > limit)
    throw RuntimeFailure(message(
        "backward",
        std::string("an estimated peak memory within the limit of ") + std::to_string(limit) +
            " bytes",
        std::to_string(mem.total()) + " bytes (control maps " + std::to_string(mem.control_maps) +
            ", reachability " + std::to_string(mem.reachability) + ", cost tables " +
            std::to_string(mem.cost_tables) + ", per-stage records " +
            std::to_string(mem.per_stage) + ", workspace " + std::to_string(mem.workspace) + ")",
        // the part that is most of it decides the hint (a trial's 2^32 - 1 threads made the
        // workspace all of it, and the hint named the control maps)
        mem.workspace > mem.total() / 2
            ? "the workspace (prepared controls and per-thread scratch, for " +
                  std::to_string(opt.threads) +
                  " threads) is most of it: use fewer Options::threads (0: the cores this "
                  "process may use; a count of -1 converts to 4294967295), fewer controls, or "
                  "raise Options::memory_limit_bytes"
        : mem.total() - mem.cost_tables > limit
            ? "use fewer state points, controls or stages (the control maps and records alone "
              "exceed the limit), or raise Options::memory_limit_bytes"
            : "use fewer state points, controls or stages, do not keep every cost-to-go table "
              "(keep_cost_to_go = false, forward = policy), or raise "
              "Options::memory_limit_bytes"));
  return mem;
}

/// Calls f with the method object of `method` (a type per final-state method).
template <std::size_t N, class F>
decltype(auto) with_method(FinalStateMethod method, const MethodSetting<N>& s, F&& f) {
  if constexpr (N == 1)
    if (method == FinalStateMethod::boundary_line) return f(BoundaryLineMethod<1>{s});
  if (method == FinalStateMethod::penalty) return f(PenaltyMethod<N>{s});
  return f(LevelSetMethod<N>{s});
}

/// The method setting recorded in a backward result.
template <std::size_t N, std::size_t Mc>
MethodSetting<N> setting_of(const BackwardResult<N, Mc>& b) {
  return {&b.states,
          b.target,
          b.target_tolerance,
          b.infeasible_cost,
          bound_slack(b.states),
          b.infeasible_cost - b.negative_cost_bound};
}

/// The (stage, grid point, control) triples of `arc_hash`: the first, middle and last of
/// each (27 arcs at most), then one arc per stage. f(k, x, u) returns whether the arc says
/// something about the stage (a feasible, not vetoed arc); where it does not, the next
/// controls are tried, up to 32: a trial's model vetoed 10 of its 22 controls, and a stage
/// whose one sample was vetoed went unchecked.
template <class M, class F>
void for_sample_arcs(const Problem<M>& p, F&& f) {
  const std::size_t K = p.stages(), P = p.states.size(), C = p.controls.size();
  if (K == 0 || P == 0 || C == 0) return;
  const std::size_t ks[3] = {0, K / 2, K - 1}, qs[3] = {0, P / 2, P - 1}, cs[3] = {0, C / 2, C - 1};
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t j = 0; j < 3; ++j)
      for (std::size_t l = 0; l < 3; ++l) {
        // (each triple once: a one-stage or one-point problem repeats them)
        if ((i && ks[i] == ks[i - 1]) || (j && qs[j] == qs[j - 1]) || (l && cs[l] == cs[l - 1]))
          continue;
        (void)f(ks[i], p.states.point(qs[j]), p.controls.control(cs[l]));
      }
  // and one arc per stage at a point and control that move from stage to stage (a
  // Weyl sequence): a model or data that differ at any one stage show there
  for (std::size_t k = 0; k < K; ++k) {
    const auto mix = static_cast<std::uint64_t>(k + 1) * 0x9E3779B97F4A7C15ULL;
    const auto x = p.states.point(static_cast<std::size_t>((mix >> 17) % P));
    const auto c0 = static_cast<std::size_t>((mix >> 41) % C);
    for (std::size_t i = 0; i < std::min<std::size_t>(C, 32); ++i)
      if (f(k, x, p.controls.control((c0 + i) % C))) break;
  }
}

/// Hashes of the model's arcs at the sample triples, in the form the engine runs (see
/// BackwardResult::arc_hash): 64-bit FNV-1a over the bits of each arc's feasibility, cost and
/// next state, over all of them (`all`) and per stage (`stage`: the arcs of stage k, so that a
/// refusal can name the stages that differ; 8 bytes a stage).
struct ArcHashes {
  std::uint64_t all = 0;
  std::vector<std::uint64_t> stage;
  /// the final bounds and the terminal cost at 17 grid points inside them (a trial changed a
  /// parameter only the terminal cost uses, and forward() took the old result as optimal)
  std::uint64_t terminal = 0;
};

template <class M>
ArcHashes arc_hashes(const Problem<M>& p, ModelForm form) {
  constexpr std::uint64_t basis = 0xcbf29ce484222325ULL;
  ArcHashes r{basis, std::vector<std::uint64_t>(p.stages(), basis)};
  const auto mix = [](std::uint64_t& h, double v) {
    std::uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    for (int i = 0; i < 8; ++i) h = (h ^ ((b >> (8 * i)) & 0xffU)) * 0x100000001b3ULL;
  };
  for_sample_arcs(p, [&](std::size_t k, const auto& x, const auto& u) {
    const auto a = evaluate_arc(p.model, form, x, u, p.exogenous[k], p.stage(k));
    std::array<double, M::state_dim + 2> v{a.feasible ? 1.0 : 0.0, a.feasible ? a.cost : 0.0};
    for (std::size_t d = 0; d < M::state_dim; ++d) v[d + 2] = a.feasible ? a.next[d] : 0.0;
    for (const double e : v) mix(r.all, e), mix(r.stage[k], e);
    return a.feasible;
  });
  // each stage's bounds (a trial's changed Problem::bounds passed), and the terminal stage's
  const auto mix_box = [&](std::uint64_t& h, const Box<M::state_dim>& b) {
    for (std::size_t d = 0; d < M::state_dim; ++d) mix(h, b.lo[d]), mix(h, b.hi[d]);
  };
  const std::size_t K = p.stages(), P = p.states.size();
  for (std::size_t k = 0; k < K; ++k)
    mix_box(r.stage[k], p.bounds_at(k)), mix_box(r.all, p.bounds_at(k));
  r.terminal = basis;
  const Box<M::state_dim> bN = p.bounds_at(K);
  mix_box(r.terminal, bN);
  if constexpr (HasTerminalCost<M>) {
    const State<M::state_dim> slack = bound_slack(p.states);
    for (std::size_t i = 0; P != 0 && i <= 16; ++i) {
      const State<M::state_dim> x = p.states.point(i * (P - 1) / 16);
      if (inside(x, bN, slack)) mix(r.terminal, static_cast<double>(p.model.terminal_cost(x)));
    }
  }
  mix(r.all, static_cast<double>(r.terminal));
  if (r.all == 0) r.all = 1;  // (0 means "not recorded")
  return r;
}

/// The stages whose sample arcs differ from those recorded, as text ("stages 17, 18 and 40"; the
/// first 8 and how many more), or "" when none or nothing was recorded per stage.
inline std::string differing_stages(const std::vector<std::uint64_t>& was,
                                    const std::vector<std::uint64_t>& now) {
  if (was.size() != now.size()) return "";
  std::vector<std::size_t> ks;
  for (std::size_t k = 0; k < now.size(); ++k)
    if (was[k] != now[k]) ks.push_back(k);
  std::string t;
  const std::size_t shown = std::min<std::size_t>(ks.size(), 8);
  for (std::size_t i = 0; i < shown; ++i)
    t += (i == 0                                 ? ""
          : i + 1 == shown && shown == ks.size() ? " and "
                                                 : ", ") +
         std::to_string(ks[i]);
  if (ks.size() > shown) t += " and " + std::to_string(ks.size() - shown) + " more";
  return ks.empty() ? t : (ks.size() == 1 ? "stage " : "stages ") + t;
}

/// A split or point-split model's `step` and the form the engine runs give the same arcs
/// (docs/concepts.md requires it; the engine calls `step` only with `use_split = false`):
/// checked at the sample triples (27 + one per stage), to rounding. A `step` that throws is not
/// compared.
template <class M>
void check_forms_agree(const Problem<M>& p, ModelForm form) {
  if constexpr (form_of<M>() != ModelForm::plain) {
    if (form == ModelForm::plain) return;
    const auto close = [](double a, double b) {
      return a == b || (std::isnan(a) && std::isnan(b)) ||
             std::abs(a - b) <= 1e-9 * std::max({std::abs(a), std::abs(b), 1e-12});
    };
    for_sample_arcs(p, [&](std::size_t k, const auto& x, const auto& u) {
      const Stage st = p.stage(k);
      const auto prep = p.model.prepare(u, p.exogenous[k], st);
      if (vetoed(prep)) return false;  // a veto overrides step (docs/concepts.md)
      StepResult<M::state_dim> plain;
      try {
        plain = p.model.step(x, u, p.exogenous[k], st);
      } catch (...) {
        return false;
      }
      const auto r = evaluate_prepared(p.model, form, x, u, p.exogenous[k], st, prep);
      bool same = plain.feasible == r.feasible;
      if (same && r.feasible) {
        same = close(plain.cost, r.cost);
        for (std::size_t d = 0; d < M::state_dim; ++d)
          same = same && close(plain.next[d], r.next[d]);
      }
      if (same) return plain.feasible;
      const auto arc = [](const StepResult<M::state_dim>& a) {
        if (!a.feasible) return std::string("infeasible");
        std::string t = "cost " + num(a.cost) + ", next (";
        for (std::size_t d = 0; d < M::state_dim; ++d) t += (d ? ", " : "") + num(a.next[d]);
        return t + ")";
      };
      std::string at = "stage " + std::to_string(k) + ", state (";
      for (std::size_t d = 0; d < M::state_dim; ++d) at += (d ? ", " : "") + num(x[d]);
      at += "), control (";
      for (std::size_t d = 0; d < M::control_dim; ++d) at += (d ? ", " : "") + num(u[d]);
      fail_input(
          "model",
          std::string("step() and the ") + to_string(form) +
              " form to give the same arc (docs/concepts.md)",
          "at " + at + "): step() " + arc(plain) + ", the " + to_string(form) + " form " + arc(r),
          "make the two compute the same arc; Options::use_split = false runs step() "
          "only");
    });
  }
}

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
  // the same arcs at the sample triples: other exogenous data or model parameters with the
  // same sizes would otherwise give a trajectory of the old problem's policy
  std::string at;
  bool same = true;
  if (b.arc_hash != 0) {
    const ArcHashes h = arc_hashes(p, b.diagnostics.model_form);
    same = h.all == b.arc_hash;
    if (!same) {
      const std::string ks = differing_stages(b.stage_hash, h.stage);
      if (!ks.empty()) at = " (its arcs or bounds differ at " + ks + ")";
      if (b.terminal_hash != 0 && h.terminal != b.terminal_hash)
        at += " (its terminal cost or final bounds differ)";
    }
  }
  const Box<M::state_dim> band = target_band(p.target, p.states);
  for (std::size_t d = 0; d < M::state_dim; ++d)
    same = same && band.lo[d] == b.target.lo[d] && band.hi[d] == b.target.hi[d];
  for (std::size_t d = 0; d < M::state_dim; ++d)
    same = same && p.states.axis(d).lo() == b.states.axis(d).lo() &&
           p.states.axis(d).hi() == b.states.axis(d).hi();
  if (!same)
    fail_input("forward", "a backward result of this problem",
               "one whose model gives other arcs or terminal costs, or whose bounds, grid or "
               "target differ, with the same sizes (other exogenous data, model parameters, "
               "stage durations or bounds)" +
                   at,
               "run backward() again on this problem, or call solve()");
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

/// The DP recursion: cost-to-go and control map of every stage, from N-1 down to 0.
/// Throws InvalidInput for a malformed problem, RuntimeFailure when the model returns a
/// non-finite result for a feasible point or the memory estimate exceeds the limit, and
/// Cancelled when `opt.cancel` is set. An exception thrown by the model reaches the caller.
template <class M>
BackwardOf<M> backward(const Problem<M>& p, const Options& opt = {}) {
  const auto t0 = std::chrono::steady_clock::now();
  const MemoryEstimate mem = detail::check_backward_inputs(p, opt);
  const ModelForm form = detail::form_for<M>(opt);
  BackwardOf<M> r;
  r.states = p.states;
  r.controls = p.controls;
  r.stages = p.stages();
  r.method = opt.final_state;
  r.target = detail::target_band(p.target, p.states);
  r.target_tolerance = detail::target_tolerance(p.states, opt.target_tolerance);
  const bool penalty = opt.final_state == FinalStateMethod::penalty;
  const detail::CostBounds bounds =
      penalty ? detail::path_cost_bounds(p, form) : detail::CostBounds{};
  r.infeasible_cost = opt.infeasible_cost > 0 ? opt.infeasible_cost
                      : penalty               ? detail::automatic_infeasible_cost(bounds.abs)
                                              : 1e10;  // level set and boundary line: only a marker
  // negative costs take a start that carries the penalty below the infeasible cost, by up to
  // `negative`; a clean start costs at most `abs` (a trial's fishery: target_missed at -1098.9
  // for a target out of reach, automatic or explicit cost alike)
  if (penalty && std::isfinite(bounds.abs) && bounds.negative > 0 &&
      r.infeasible_cost - bounds.negative >= bounds.abs)
    r.negative_cost_bound = bounds.negative;
  detail::check_forms_agree(p, form);
  {
    detail::ArcHashes h = detail::arc_hashes(p, form);
    r.arc_hash = h.all;
    r.stage_hash = std::move(h.stage);
    r.terminal_hash = h.terminal;
  }
  detail::with_method(opt.final_state, detail::setting_of(r), [&](auto method) {
    detail::BackwardPass<M, decltype(method)>(p, opt, method, r).run();
  });
  r.diagnostics.memory = mem;
  r.diagnostics.infeasible_cost = r.infeasible_cost;
  r.diagnostics.backward_s = detail::seconds_since(t0);
  return r;
}

/// Simulates the optimal trajectory from x0 using a backward pass of the same problem.
/// `opt.forward` selects policy- or value-based control (value needs kept cost tables).
template <class M>
SolutionOf<M> forward(const Problem<M>& p, const BackwardOf<M>& b, const State<M::state_dim>& x0,
                      const Options& opt = {}) {
  const auto t0 = std::chrono::steady_clock::now();
  detail::check_backward_matches(p, b);
  detail::check_x0(p, x0);
  if (opt.forward == ForwardMode::value && !b.has_cost_tables()) {
    std::size_t kept = 0;
    for (std::size_t k = 0; k <= b.stages; ++k) kept += b.has_cost_table(k) ? 1 : 0;
    detail::fail_input("forward",
                       "a backward result with every stage's cost-to-go table for "
                       "value-based forward simulation",
                       kept == 0 ? std::string("a result without them")
                                 : "a result with the tables of the last " + std::to_string(kept) +
                                       " of " + std::to_string(b.stages + 1) + " stages",
                       "set Options::keep_cost_to_go = true for backward(), use forward = "
                       "automatic (value-based over the kept stages), or call solve()");
  }
  SolutionOf<M> s = detail::with_method(b.method, detail::setting_of(b), [&](auto method) {
    return detail::ForwardPass<M, decltype(method)>(p, b, opt, method).run(x0);
  });
  s.diagnostics.forward_s = detail::seconds_since(t0);
  return s;
}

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

namespace detail {
/// x0 written as a braced list: exactly one value per state (a trial's {0.6, 25.0} for three
/// states compiled, the third state 0, and the error spoke only of a start outside the grid).
template <std::size_t N>
State<N> start_of(std::initializer_list<double> x0) {
  if (x0.size() != N)
    fail_input("x0",
               std::to_string(N) + (N == 1 ? " value (one per state)" : " values (one per state)"),
               std::to_string(x0.size()) + (x0.size() == 1 ? " value" : " values"),
               "give the start of every state, in the grid's order");
  State<N> x{};
  std::copy(x0.begin(), x0.end(), x.begin());
  return x;
}
}  // namespace detail

/// solve() with x0 as a braced list, {soc0, temp0}: one value per state, checked (a shorter
/// list would otherwise fill the missing states with 0).
template <class M>
SolutionOf<M> solve(const Problem<M>& p, std::initializer_list<double> x0, Options opt = {}) {
  return solve(p, detail::start_of<M::state_dim>(x0), std::move(opt));
}

/// forward() with x0 as a braced list: one value per state, checked.
template <class M>
SolutionOf<M> forward(const Problem<M>& p, const BackwardOf<M>& b, std::initializer_list<double> x0,
                      const Options& opt = {}) {
  return forward(p, b, detail::start_of<M::state_dim>(x0), opt);
}

/// Applies a given control sequence (one per stage) from x0 with the model alone: no grid, no
/// bounds, no target; a control vetoed by a split model's prepared part is infeasible. Status
/// `trajectory_infeasible` at the first infeasible step, else `optimal` with the message
/// "simulated: ..." (every step feasible; the final state is not checked against the target,
/// the bounds or the grid: compare `states.back()` with them yourself).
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
  const detail::Admission<N> anywhere = detail::unbounded_admission<N>();
  for (std::size_t k = 0; k < K; ++k) {
    const Stage st = p.stage(k);
    StepResult<N> res =
        detail::evaluate_arc(p.model, form_of<M>(), x, controls[k], p.exogenous[k], st);
    if (const auto v = anywhere(res); v != detail::ArcVerdict::admissible) {
      s.status = Status::trajectory_infeasible;
      s.lost_at_stage = k;
      s.message = detail::message(
          "simulate",
          "a feasible arc at stage " + std::to_string(k) + " (control " +
              detail::vec_str(controls[k].data(), M::control_dim) + " at state " +
              detail::state_str(x) + ")",
          v == detail::ArcVerdict::bad
              ? "a non-finite result (cost " + detail::num(res.cost) + ", next state " +
                    detail::state_str(res.next) + ")"
              : std::string("feasible = false from the model (its step, or the prepare of a "
                            "split model, which vetoes the control)"),
          "simulate applies the controls as given, without grid or bounds: pass controls the "
          "model accepts at those states, e.g. a solution's controls of the same problem");
      s.diagnostics.forward_s = detail::seconds_since(t0);
      return s;
    }
    detail::record_signals(s, p.model, k, x, controls[k], p.exogenous[k], st);
    s.controls.push_back(controls[k]);
    s.stage_costs.push_back(res.cost);
    x = res.next;
    s.states.push_back(x);
  }
  s.total_cost = detail::total_cost(p.model, s.stage_costs, x);
  s.status = Status::optimal;
  s.message =
      "simulated: every step feasible (simulate checks neither the target nor the bounds nor "
      "the grid: compare the final state with them)";
  s.diagnostics.forward_s = detail::seconds_since(t0);
  return s;
}

/// simulate() with x0 as a braced list: one value per state, checked.
template <class M>
SolutionOf<M> simulate(const Problem<M>& p, std::initializer_list<double> x0,
                       const std::vector<Control<M::control_dim>>& controls) {
  return simulate(p, detail::start_of<M::state_dim>(x0), controls);
}

}  // namespace dpems
