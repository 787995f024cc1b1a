#pragma once
/// \file detail/backward_pass.hpp
/// The DP recursion of one final-state method: the terminal tables, then one stage at a time
/// from N-1 down to 0, each stage a set of independent segment tasks run on the thread pool.
/// A segment's controls run through the one kernel chosen for the pass; the method chooses each
/// point's cost-to-go and control from the running minima (docs/architecture.md).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "dpems/concepts.hpp"
#include "dpems/detail/admission.hpp"
#include "dpems/detail/forms.hpp"
#include "dpems/detail/kernels/avx2.hpp"
#include "dpems/detail/kernels/fused_avx512.hpp"
#include "dpems/detail/kernels/portable.hpp"
#include "dpems/detail/kernels/simd_common.hpp"
#include "dpems/detail/large_block.hpp"
#include "dpems/detail/methods/boundary_line.hpp"
#include "dpems/detail/methods/common.hpp"
#include "dpems/detail/thread_pool.hpp"
#include "dpems/detail/workspace.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"
#include "dpems/solution.hpp"

namespace dpems::detail {

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// Stages (of 0..K) whose cost-to-go tables a backward pass with `opt` keeps: all, or the tail.
inline std::size_t kept_stages(const Options& opt, std::size_t K) noexcept {
  if (opt.keep_cost_to_go || opt.forward == ForwardMode::value) return K + 1;
  return std::min(opt.keep_last_stages, K + 1);
}

/// Whether the backward pass keeps every grid point's point data for the whole solve.
template <class M>
bool caches_point_data(const Options& opt) noexcept {
  return StageFreePointData<M> && form_for<M>(opt) == ModelForm::point_split;
}

template <class M, class Method>
class BackwardPass {
  static constexpr std::size_t N = M::state_dim, Mc = M::control_dim, L = segment_length;
  using PD = PointDataT<M>;
  using Prep = PreparedT<M>;
  using Work = Scratch<N, PD, Prep>;

  /// What every segment task of one stage reads.
  struct StageView {
    std::size_t k;
    Stage st;
    const typename M::Exogenous* w;
    Box<N> cur;
    Admission<N> admit;
    const double *jn, *ln;
    const double* jv;       ///< the next cost-to-go as the vector kernels read it (see fold_lines)
    const double *dj, *dl;  ///< jv's and ln's differences along axis 0 (axis0_differences)
    bool vector;            ///< whether the vector kernel runs this stage (else the portable one)
  };
  /// One segment: row `row` of the contiguous axis, points [i0, i0 + len).
  struct Segment {
    std::size_t task, base, i0, len, active;
    State<N> x;
    PointStore<PD, L>* pd;
  };
  using SegmentFn = void (BackwardPass::*)(const StageView&, std::size_t, unsigned);

 public:
  BackwardPass(const Problem<M>& p, const Options& opt, Method method, BackwardOf<M>& r)
      : p_(p),
        opt_(opt),
        m_(method),
        r_(r),
        g_(p.states),
        fg_(p.states),
        form_(form_for<M>(opt)),
        kernel_(choose_kernel(p.states, opt, fuses<M>(form_))) {
    if constexpr (Method::id == FinalStateMethod::boundary_line) m_.lines = &r_.boundary;
  }

  void run() {
    allocate();
    terminal();
    for (std::size_t k = K(); k-- > 0;) {
      if (opt_.cancel && opt_.cancel->load())
        throw Cancelled(std::string("dpems: backward: cancelled at stage ") + std::to_string(k));
      stage(k);
      if (opt_.progress) opt_.progress(K() - k, K());
    }
    finish();
  }

 private:
  std::size_t K() const noexcept { return p_.stages(); }
  std::size_t P() const noexcept { return g_.size(); }
  std::size_t C() const noexcept { return p_.controls.size(); }

  void allocate() {
    r_.control_map = ControlMap(K(), P(), C(), false);
    r_.reachable = ReachableMap(K(), P());
    for (auto* v : {&r_.diagnostics.reachable_share, &r_.diagnostics.reachable_lo,
                    &r_.diagnostics.reachable_hi})
      v->assign(K() + 1, 0.0);
    r_.diagnostics.admissible_arcs.assign(K(), 0);
    first_kept_ = K() + 1 - kept_stages(opt_, K());
    if (first_kept_ <= K()) {
      r_.cost = StageTables(K(), P(), first_kept_, false);
      if (Method::level) r_.level = StageTables(K(), P(), first_kept_, false);
    }
    cvals_.resize(C());
    for (std::size_t c = 0; c < C(); ++c) cvals_[c] = p_.controls.control(c);
    Jn_.assign(P(), 0.0);
    Jc_.assign(P(), 0.0);
    if (Method::level) Ln_.assign(P(), 0.0), Lc_.assign(P(), 0.0);
    if (kernel_ != KernelUsed::portable) {
      DJn_.assign(P(), 0.0);
      DJc_.assign(P(), 0.0);
      if (Method::level) DLn_.assign(P(), 0.0), DLc_.assign(P(), 0.0);
    }
    if (form_ != ModelForm::plain) prepared_.resize(C());
    veto_.assign(C(), 0);
    pd_cache_.resize(caches_point_data<M>(opt_) ? segments_of(g_) : 0);
    start_threads();
    touch_parallel({r_.control_map.raw(), r_.cost.raw(), r_.level.raw()},
                   [this](std::size_t tasks, const auto& f) { run_tasks(tasks, f); });
    select_segment_fn();
  }

  /// f(task, worker) for every task, on the pool when there is one.
  void run_tasks(std::size_t tasks, const std::function<void(std::size_t, unsigned)>& f) {
    if (pool_) {
      pool_->run(tasks, f);
    } else {
      for (std::size_t t = 0; t < tasks; ++t) f(t, 0);
    }
  }

  void start_threads() {
    const unsigned want = threads_for(opt_, P(), C(), segments_of(g_));
    if (want > 1) pool_ = std::make_unique<ThreadPool>(want);
    const unsigned got = pool_ ? pool_->size() : 1U;
    // (the count asked of the system: an explicit count capped at one thread a segment, which
    // phev_study had called refused by a process limit)
    r_.diagnostics.threads_requested = want;
    r_.diagnostics.threads = got;
    for (unsigned t = 0; t < got; ++t) work_.push_back(std::make_unique<Work>());
  }

  /// Stage N: terminal cost and target, per the method.
  void terminal() {
    const Box<N> bN = p_.bounds_at(K());
    if constexpr (requires { m_.start(p_); }) m_.start(p_);
    for (std::size_t q = 0; q < P(); ++q) {
      const State<N> x = g_.point(q);
      const bool in = inside(x, bN, m_.s.slack);
      // asked only inside the final bounds: every method gives the points outside them the
      // infeasible cost, whatever the terminal cost (the step is not called there either)
      double tc = 0.0;
      if constexpr (HasTerminalCost<M>)
        if (in) tc = static_cast<double>(p_.model.terminal_cost(x));
      if (!std::isfinite(tc))
        throw RuntimeFailure(message(
            "terminal_cost", "a finite terminal cost", num(tc) + " at state " + state_str(x),
            "return a finite value at every grid point inside the final bounds"));
      double L = 0.0;
      m_.terminal(x, tc, in, Jn_[q], Method::level ? Ln_[q] : L);
    }
    if (!DJn_.empty()) {
      axis0_differences(Jn_.data(), DJn_.data(), g_.extent(0), P());
      if (Method::level) axis0_differences(Ln_.data(), DLn_.data(), g_.extent(0), P());
    }
    record(K());
  }

  /// One stage: the controls' prepared parts, the method's stage set-up, every segment, then
  /// the non-finite check and the record.
  void stage(std::size_t k) {
    StageView v{k,
                p_.stage(k),
                &p_.exogenous[k],
                p_.bounds_at(k),
                admission_into(p_, k, opt_.out_of_grid),
                Jn_.data(),
                Method::level ? Ln_.data() : nullptr,
                Jn_.data(),
                DJn_.data(),
                Method::level ? DLn_.data() : nullptr,
                kernel_ != KernelUsed::portable};
    if constexpr (form_of<M>() != ModelForm::plain) {
      if (form_ != ModelForm::plain)
        for (std::size_t c = 0; c < C(); ++c)
          prepared_[c] = p_.model.prepare(cvals_[c], *v.w, v.st);
      // the veto holds in every form: a plain evaluation of a split model honours it too
      if constexpr (HasPreparedFeasible<Prep>)
        for (std::size_t c = 0; c < C(); ++c)
          veto_[c] = vetoed(form_ != ModelForm::plain ? prepared_[c]
                                                      : p_.model.prepare(cvals_[c], *v.w, v.st));
    }
    if constexpr (Method::id == FinalStateMethod::boundary_line) {
      // the lines of stage k: one search per control, on the pool
      const auto run = [&](std::size_t n, const auto& f) {
        run_tasks(n, [&](std::size_t c, unsigned) { f(c); });
      };
      m_.begin_stage(p_, form_, k, Jn_, form_ != ModelForm::plain ? prepared_.data() : nullptr,
                     run);
    }
    if constexpr (Method::id == FinalStateMethod::boundary_line) {
      if (v.vector) {
        v.vector = fold_lines(g_.axis(0), r_.boundary[k + 1], Jn_, Jfold_);
        v.jv = Jfold_.data();
        DJfold_.resize(P());
        axis0_differences(Jfold_.data(), DJfold_.data(), g_.extent(0), P());
        v.dj = DJfold_.data();
      }
    }
    const auto job = [&](std::size_t task, unsigned worker) {
      (this->*segment_fn_)(v, task, worker);
    };
    const std::size_t before = admissible_so_far();
    run_tasks(segments_of(g_), job);
    r_.diagnostics.admissible_arcs[k] = admissible_so_far() - before;
    report_bad(k);
    if (!DJc_.empty()) split_row_differences();
    Jn_.swap(Jc_);
    if (Method::level) Ln_.swap(Lc_);
    DJn_.swap(DJc_);
    DLn_.swap(DLc_);
    record(k);
  }

  // ---- segments -------------------------------------------------------------------------

  /// The instruction set of a segment function.
  enum class Isa { portable, avx2, avx512 };

  template <ModelForm F>
  void select_for_form() {
    switch (kernel_) {
      case KernelUsed::avx512:
      case KernelUsed::avx512_fused:
        segment_fn_ = &BackwardPass::segment<F, Isa::avx512>;
        break;
      case KernelUsed::avx2:
      case KernelUsed::avx2_fused:
        segment_fn_ = &BackwardPass::segment<F, Isa::avx2>;
        break;
      default:
        segment_fn_ = &BackwardPass::segment<F, Isa::portable>;
    }
  }

  void select_segment_fn() {
    if (form_ == ModelForm::point_split) {
      if constexpr (form_of<M>() == ModelForm::point_split)
        select_for_form<ModelForm::point_split>();
    } else if (form_ == ModelForm::split) {
      if constexpr (form_of<M>() != ModelForm::plain) select_for_form<ModelForm::split>();
    } else {
      select_for_form<ModelForm::plain>();
    }
  }

  template <ModelForm F, Isa I>
  void segment(const StageView& v, std::size_t task, unsigned worker) {
    Work& s = *work_[worker];
    Segment seg = begin_segment<F>(v, task, s);
    if (seg.active != 0) {
      if constexpr (I != Isa::portable && simd_capable<I>())
        v.vector ? simd_controls<F, I>(v, seg, s) : portable_controls<F>(v, seg, s);
      else
        portable_controls<F>(v, seg, s);
    }
    write_back(v, seg, s);
  }

  /// Whether this build has a vector kernel of instruction set I for this state count and
  /// method (the run-time conditions are choose_kernel's).
  template <Isa I>
  static constexpr bool simd_capable() noexcept {
#if defined(DPEMS_HAVE_AVX512_PASS2)
    if (I == Isa::avx512 && N <= 4) return true;
#endif
#if defined(DPEMS_HAVE_AVX2_PASS2)
    if (I == Isa::avx2 && N <= 4) return true;
#endif
    return false;
  }

  /// Bounds flags, reset minima and (once, or per stage) point data of a segment.
  template <ModelForm F>
  Segment begin_segment(const StageView& v, std::size_t task, Work& s) {
    const std::size_t n0 = g_.extent(0), per_row = (n0 + L - 1) / L;
    const std::size_t i0 = (task % per_row) * L, base = (task / per_row) * n0;
    Segment seg{task,
                base,
                i0,
                std::min(n0, i0 + L) - i0,
                0,
                g_.point(base),
                pd_cache_.empty() ? &s.pd : &pd_cache_[task]};
    const bool fill_pd = pd_cache_.empty() || v.k + 1 == K();
    const std::vector<double>& ax0 = g_.axis(0).points();
    for (std::size_t t = 0; t < seg.len; ++t) {
      seg.x[0] = ax0[i0 + t];
      s.inb[t] = inside(seg.x, v.cur, m_.s.slack) ? 1.0 : 0.0;
      seg.active += s.inb[t] != 0.0 ? 1 : 0;
      s.bJ[t] = s.bJt[t] = s.bL[t] = s.bLt[t] = std::numeric_limits<double>::infinity();
      s.jL[t] = m_.s.inf_cost;
      s.aJ[t] = s.aJt[t] = s.aL[t] = -1.0;
      if constexpr (F == ModelForm::point_split)
        if (fill_pd) seg.pd->set(t, point_data_of(p_.model, seg.x, v.st));
    }
    // (the fused kernels read the flags past len too: there they make every control infeasible)
    std::fill(s.inb + seg.len, s.inb + L, 0.0);
    return seg;
  }

  /// Pass 1: the model for every point of the segment and control c, into (nx, cost, feas)
  /// with rows L apart (a loop the compiler vectorises when the model's code is branch-free).
  template <ModelForm F>
  void model_pass(const StageView& v, const Segment& seg, const Work& s, std::size_t c, double* nx,
                  double* cost, double* feas) const {
    const double* x0 = g_.axis(0).points().data() + seg.i0;
    if constexpr (F == ModelForm::point_split) {
      pass1_point(p_.model, x0, seg.x, *seg.pd, prepared_[c], v.st, seg.len, nx, cost, feas, s.inb);
    } else {
      const Prep& prep = F == ModelForm::plain ? none_ : prepared_[c];
      if constexpr (F == ModelForm::plain)
        pass1_plain(p_.model, x0, seg.x, cvals_[c], *v.w, prep, v.st, seg.len, nx, cost, feas,
                    s.inb);
      else
        pass1_split(p_.model, x0, seg.x, cvals_[c], *v.w, prep, v.st, seg.len, nx, cost, feas,
                    s.inb);
    }
  }

  /// The portable kernel: pass 1 and pass 2 (the method's) per control.
  template <ModelForm F>
  void portable_controls(const StageView& v, const Segment& seg, Work& s) {
    const bool uniform = all_uniform();
    for (std::size_t c = 0; c < C(); ++c) {
      if (veto_[c]) continue;
      s.evals += seg.active;
      model_pass<F>(v, seg, s, c, &s.nx[0][0], s.cost, s.feas);
      const double cv = static_cast<double>(c);
      if constexpr (Method::id == FinalStateMethod::boundary_line) {
        boundary_pass2(g_.axis(0), r_.boundary[v.k + 1], v.admit, m_.s.slack[0], &s.nx[0][0],
                       s.cost, s.feas, seg.len, v.jn, cv, s.bJ, s.aJ, s.okv, s.nfv);
      } else {
        State<N> nlo = v.admit.lo, nhi = v.admit.hi;
        const bool clamp = opt_.out_of_grid == OutOfGrid::clamp;
        const double tol = m_.s.tolerance;
        (uniform ? pass2<N, Method::level, true>
                 : pass2<N, Method::level, false>)(fg_, nlo, nhi, clamp, &s.nx[0][0], s.cost,
                                                   s.feas, seg.len, v.jn, v.ln, tol, cv, s.bJ, s.aJ,
                                                   s.bJt, s.aJt, s.bL, s.aL, s.jL, s.bLt, s.okv,
                                                   s.nfv);
      }
      double infeasible = 0, bad_here = 0;
      for (std::size_t t = 0; t < seg.len; ++t) {
        infeasible += s.inb[t] - s.okv[t];
        bad_here += s.nfv[t];
      }
      s.infeasible += static_cast<std::size_t>(infeasible);
      if (bad_here != 0.0) find_bad(seg, s, c, &s.nx[0][0], s.cost, s.feas);
    }
  }

  /// The vector kernels: batches of control_batch (8) controls, pass 1 per control then pass 2
  /// over the batch, or (fused) batches of fused_batch (32), both passes per block of points.
  template <ModelForm F, Isa I>
  void simd_controls(const StageView& v, const Segment& seg, Work& s) {
    constexpr bool fused = fused_form<F>();
    constexpr std::size_t batch_size = fused ? fused_batch : control_batch;
    SimdAxes<N> ax = simd_axes_;
    for (std::size_t d = 0; d < N; ++d)
      ax.next_lo[d] = v.admit.lo[d], ax.next_hi[d] = v.admit.hi[d];
    if constexpr (Method::id == FinalStateMethod::boundary_line) {
      // between the next stage's lines (with slack), then onto them (boundary_pass2)
      const BoundaryLine& bl = r_.boundary[v.k + 1];
      const double sl = m_.s.slack[0], inf = std::numeric_limits<double>::infinity();
      ax.next_lo[0] = bl.empty ? inf : std::max(ax.next_lo[0], bl.lo - sl);
      ax.next_hi[0] = bl.empty ? -inf : std::min(ax.next_hi[0], bl.hi + sl);
      ax.line_lo[0] = bl.lo;
      ax.line_hi[0] = bl.hi;
    }
    const double* ax0 = g_.axis(0).points().data() + seg.i0;
    if constexpr (fused)
      for (std::size_t t = 0; t < L; ++t) s.x0s[t] = ax0[std::min(t, seg.len - 1)];
    std::size_t nb = 0;
    constexpr unsigned lines = Method::id == FinalStateMethod::boundary_line ? clamp_lines : 0U;
    const auto flush = [&] {
      opt_.out_of_grid == OutOfGrid::clamp ? simd_flush<F, I, clamp_grid | lines>(v, seg, s, ax, nb)
                                           : simd_flush<F, I, lines>(v, seg, s, ax, nb);
      nb = 0;
    };
    for (std::size_t c = 0; c < C(); ++c) {
      if (veto_[c]) continue;
      s.evals += seg.active;
      if constexpr (F == ModelForm::point_split) s.batch_preps[nb] = &prepared_[c];
      s.batch_controls[nb++] = static_cast<double>(c);
      if (nb == batch_size) {
        if constexpr (!fused) batch_model_pass<F>(v, seg, s);  // unfused: a full batch at once
        flush();
      }
    }
    if constexpr (!fused)  // the last, partial batch: per control
      for (std::size_t b = 0; b < nb; ++b) {
        double* slot = s.batch[b];
        model_pass<F>(v, seg, s, static_cast<std::size_t>(s.batch_controls[b]), slot, slot + N * L,
                      slot + (N + 1) * L);
      }
    if (nb != 0) flush();
  }

  /// Pass 1 of a full batch of plain or split steps (pass1_batch), into s.batch.
  template <ModelForm F>
  void batch_model_pass(const StageView& v, const Segment& seg, Work& s) const {
    constexpr std::size_t B = control_batch;
    std::array<Control<M::control_dim>, B> us;
    std::array<Prep, B> preps;
    for (std::size_t b = 0; b < B; ++b) {
      const auto c = static_cast<std::size_t>(s.batch_controls[b]);
      us[b] = cvals_[c];
      preps[b] = F == ModelForm::plain ? none_ : prepared_[c];
    }
    pass1_batch<F, B>(p_.model, g_.axis(0).points().data() + seg.i0, seg.x, us, preps, *v.w, v.st,
                      seg.len, &s.batch[0][0], (N + 2) * L, s.inb);
  }

  /// Whether the vector kernels run form F fused (the model inlined into the kernel): a
  /// point-split model, or a step in form F that is a template over the number type.
  template <ModelForm F>
  static constexpr bool fused_form() noexcept {
    return fuses<M>(F);  // (workspace.hpp: the kernel choice asks the same)
  }

  /// The model half of a fused kernel for form F (see fused_avx512).
  template <ModelForm F>
  auto model_block(const StageView& v, const Segment& seg, const Work& s) const {
    if constexpr (F == ModelForm::point_split)
      return PointSplitBlock<N, M, PD, Prep>{p_.model,      s.x0s, seg.x, *seg.pd,
                                             s.batch_preps, v.st,  s.inb};
    else
      return VectorStepBlock<N, F, M>{
          p_.model,         s.x0s, seg.x, cvals_.data(), prepared_.data(),
          s.batch_controls, v.w,   v.st,  s.inb};
  }

  /// The vector pass 2 of instruction set I over a batch (fused: passes 1 and 2).
  template <ModelForm F, Isa I, unsigned Clamp>
  void simd_pass(const StageView& v, const Segment& seg, Work& s, const SimdAxes<N>& ax,
                 std::size_t nb, SimdPathCounts& paths) const {
    constexpr bool Lv = Method::level;
    const SimdMinima mins{s.bJ, s.aJ, s.bJt, s.aJt, s.bL, s.aL, s.jL, s.bLt};
    const double tol = m_.s.tolerance;
    if constexpr (I == Isa::avx512) {
#if defined(DPEMS_HAVE_AVX512_PASS2)
      if constexpr (N <= 4) {
        if constexpr (fused_form<F>())
          fused_avx512<N, Lv, Clamp>(ax, model_block<F>(v, seg, s), s.batch_controls, nb, seg.len,
                                     v.jv, v.ln, v.dj, v.dl, tol, mins, paths);
        else
          pass2_avx512<N, Lv, Clamp, L>(ax, &s.batch[0][0], s.batch_controls, nb, seg.len, v.jv,
                                        v.ln, v.dj, v.dl, tol, mins, nullptr, nullptr, paths);
      }
#endif
    } else {
#if defined(DPEMS_HAVE_AVX2_PASS2)
      if constexpr (N <= 4) {
        if constexpr (fused_form<F>())
          fused_avx2<N, Lv, Clamp>(ax, model_block<F>(v, seg, s), s.batch_controls, nb, seg.len,
                                   v.jv, v.ln, v.dj, v.dl, tol, mins, paths);
        else
          pass2_avx2<N, Lv, Clamp, L>(ax, &s.batch[0][0], s.batch_controls, nb, seg.len, v.jv, v.ln,
                                      v.dj, v.dl, tol, mins, nullptr, nullptr, paths);
      }
#endif
    }
    (void)v, (void)seg, (void)s, (void)ax, (void)nb, (void)paths, (void)mins, (void)tol;
  }

  /// Pass 2 over a batch, counts, and the non-finite search.
  template <ModelForm F, Isa I, unsigned Clamp>
  void simd_flush(const StageView& v, const Segment& seg, Work& s, const SimdAxes<N>& ax,
                  std::size_t nb) {
    SimdPathCounts paths;
    simd_pass<F, I, Clamp>(v, seg, s, ax, nb, paths);
    s.paths.window += paths.window;
    s.paths.gather += paths.gather;
    s.paths.consecutive += paths.consecutive;
    s.infeasible += nb * seg.active - paths.reachable;
    if (paths.nonfinite != 0)
      for (std::size_t b = 0; b < nb; ++b) {
        const auto c = static_cast<std::size_t>(s.batch_controls[b]);
        // (fused: the model again, one control at a time, into the first slot; a fused batch
        // has more controls than s.batch has slots)
        double* slot = fused_form<F>() ? s.batch[0] : s.batch[b];
        if constexpr (fused_form<F>())
          model_pass<F>(v, seg, s, c, slot, slot + N * L, slot + (N + 1) * L);
        find_bad(seg, s, c, slot, slot + N * L, slot + (N + 1) * L);
      }
  }

  /// Rare: the first feasible point of control c with a non-finite result, for the message.
  void find_bad(const Segment& seg, Work& s, std::size_t c, const double* nx, const double* cost,
                const double* feas) const {
    for (std::size_t t = 0; t < seg.len; ++t) {
      StepResult<N> r;
      for (std::size_t d = 0; d < N; ++d) r.next[d] = nx[d * L + t];
      r.cost = cost[t];
      r.feasible = feas[t] != 0.0;
      if (Admission<N>{}(r) != ArcVerdict::bad) continue;
      const BadArc<N> b{seg.task, c, seg.i0 + t, r};
      if (b.before(s.bad)) s.bad = b;
      return;
    }
  }

  /// The method's choice per point from the running minima, into the stage's tables.
  void write_back(const StageView& v, const Segment& seg, const Work& s) {
    const std::vector<double>& ax0 = g_.axis(0).points();
    for (std::size_t t = 0; t < seg.len; ++t) {
      const std::size_t q = seg.base + seg.i0 + t;
      Choice ch{m_.s.inf_cost, m_.s.inf_cost, 0};
      if (s.inb[t] != 0.0) {
        const Minima mn{s.bJ[t], s.aJ[t], s.bJt[t], s.aJt[t], s.bL[t], s.aL[t], s.jL[t]};
        if constexpr (Method::id == FinalStateMethod::boundary_line)
          ch = m_.choose(mn, v.k, ax0[seg.i0 + t]);
        else
          ch = m_.choose(mn);
      }
      Jc_[q] = ch.J;
      if (Method::level) Lc_[q] = ch.L;
      r_.control_map.set(v.k, q, ch.arg);
    }
    if (DJc_.empty()) return;
    // the differences for the vector kernels of the stage before, here in parallel: those of
    // the segment's points but its last, which needs the next segment's first point when the
    // row goes on (split_row_differences), and is never a cell's lower corner when it ends
    const std::size_t q0 = seg.base + seg.i0, last = q0 + seg.len - 1;
    for (std::size_t q = q0; q < last; ++q) DJc_[q] = Jc_[q + 1] - Jc_[q];
    if constexpr (Method::level)
      for (std::size_t q = q0; q < last; ++q) DLc_[q] = Lc_[q + 1] - Lc_[q];
    if (seg.i0 + seg.len == g_.extent(0)) {
      DJc_[last] = 0.0;
      if constexpr (Method::level) DLc_[last] = 0.0;
    }
  }

  /// The differences at the segments' last points where a row goes on into the next segment
  /// (rows of more than L points), after every segment of the stage has written its tables.
  void split_row_differences() {
    const std::size_t n0 = g_.extent(0);
    for (std::size_t q0 = 0; q0 < P(); q0 += n0)
      for (std::size_t i = L; i < n0; i += L) {
        const std::size_t q = q0 + i - 1;
        DJc_[q] = Jc_[q + 1] - Jc_[q];
        if constexpr (Method::level) DLc_[q] = Lc_[q + 1] - Lc_[q];
      }
  }

  // ---- between stages -------------------------------------------------------------------

  /// Arcs evaluated and admissible so far, over every thread.
  std::size_t admissible_so_far() const noexcept {
    std::size_t n = 0;
    for (const auto& w : work_) n += w->evals - w->infeasible;
    return n;
  }

  void report_bad(std::size_t k) const {
    const BadArc<N>* worst = nullptr;
    for (const auto& w : work_)
      if (w->bad.task != std::numeric_limits<std::size_t>::max() &&
          (!worst || w->bad.before(*worst)))
        worst = &w->bad;
    if (!worst) return;
    const std::size_t n0 = g_.extent(0), per_row = (n0 + L - 1) / L;
    State<N> x = g_.point((worst->task / per_row) * n0);
    x[0] = g_.axis(0)[worst->i];
    // the same control at the grid's corners and centre: non-finite wherever it is feasible
    // points at the model's state-independent part (its prepare); finite somewhere, at the
    // state-dependent part (a trial's NaN above 40 degC was blamed on prepare because the one
    // other state tried was above 40 degC too)
    std::string also;
    if (form_ != ModelForm::plain) try {
        std::size_t bad = 0, good = 0;
        State<N> fine{};
        for (std::size_t corner = 0; corner <= (std::size_t{1} << N); ++corner) {
          State<N> y;
          for (std::size_t d = 0; d < N; ++d) {
            const std::size_t n = g_.extent(d);
            y[d] = g_.axis(d)[corner == (std::size_t{1} << N) ? n / 2
                              : ((corner >> d) & 1) != 0      ? n - 1
                                                              : 0];
          }
          const auto r2 =
              evaluate_arc(p_.model, form_, y, cvals_[worst->c], p_.exogenous[k], p_.stage(k));
          if (!r2.feasible) continue;
          bool finite = std::isfinite(r2.cost);
          for (std::size_t d = 0; d < N; ++d) finite = finite && std::isfinite(r2.next[d]);
          if (finite && good++ == 0) fine = y;
          if (!finite) ++bad;
        }
        if (bad > 0 && good == 0)
          also =
              "; this control's result is not finite at the grid's corners and centre either "
              "(where it is feasible there): the state-independent part (prepare) may be where "
              "it comes from";
        else if (good > 0)
          also = "; it is finite at state " + state_str(fine) +
                 ": it comes from the state-dependent part of the step, at states like " +
                 state_str(x);
      } catch (...) {
      }
    fail_non_finite(std::string("model step at stage ") + std::to_string(k) + ", state " +
                        state_str(x) + ", control " + vec_str(cvals_[worst->c].data(), Mc),
                    worst->res.cost, state_str(worst->res.next), also);
  }

  /// Reachability, its share and axis-0 range, and the kept tables of stage k (one pass; this
  /// runs on one thread between the stages).
  void record(std::size_t k) {
    const std::size_t n0 = g_.extent(0);
    std::size_t n = 0, ilo = n0, ihi = 0;
    for (std::size_t q0 = 0; q0 < P(); q0 += n0)
      for (std::size_t i = 0; i < n0; ++i) {
        const std::size_t q = q0 + i;
        if (!m_.reached(Jn_[q], Method::level ? Ln_[q] : 0.0)) continue;
        r_.reachable.set(k, q);
        ++n;
        ilo = std::min(ilo, i);
        ihi = std::max(ihi, i);
      }
    Diagnostics& d = r_.diagnostics;
    d.reachable_share[k] = static_cast<double>(n) / static_cast<double>(P());
    d.reachable_lo[k] = n ? g_.axis(0)[ilo] : std::numeric_limits<double>::quiet_NaN();
    d.reachable_hi[k] = n ? g_.axis(0)[ihi] : std::numeric_limits<double>::quiet_NaN();
    if (k >= first_kept_) {
      std::copy(Jn_.begin(), Jn_.end(), r_.cost[k].begin());
      if (Method::level) std::copy(Ln_.begin(), Ln_.end(), r_.level[k].begin());
    }
  }

  void finish() {
    r_.cost0 = Jn_;
    if (Method::level) r_.level0 = Ln_;
    Diagnostics& d = r_.diagnostics;
    for (const auto& w : work_) {
      d.evaluations += w->evals;
      d.infeasible_arcs += w->infeasible;
      d.kernel_paths.window += w->paths.window;
      d.kernel_paths.gather += w->paths.gather;
      d.kernel_paths.consecutive += w->paths.consecutive;
    }
    d.infeasible_share =
        d.evaluations ? static_cast<double>(d.infeasible_arcs) / static_cast<double>(d.evaluations)
                      : 0.0;
    for (const BoundaryLine& b : r_.boundary) {
      d.boundary_lo.push_back(b.empty ? std::numeric_limits<double>::quiet_NaN() : b.lo);
      d.boundary_hi.push_back(b.empty ? std::numeric_limits<double>::quiet_NaN() : b.hi);
    }
    d.model_form = form_;
    d.kernel = kernel_;
    if (form_ != ModelForm::point_split && kernel_ == KernelUsed::avx512_fused) d.model_lanes = 8;
    if (form_ != ModelForm::point_split && kernel_ == KernelUsed::avx2_fused) d.model_lanes = 4;
    d.control_map_bytes = r_.control_map.bytes();
    d.index_bytes = r_.control_map.width();
  }

  bool all_uniform() const noexcept {
    for (std::size_t d = 0; d < N; ++d)
      if (!g_.axis(d).is_uniform()) return false;
    return true;
  }

  const Problem<M>& p_;
  const Options& opt_;
  Method m_;
  BackwardOf<M>& r_;
  const Grid<N>& g_;
  const FastGrid<N> fg_;
  const ModelForm form_;
  const KernelUsed kernel_;
  SegmentFn segment_fn_ = nullptr;
  std::size_t first_kept_ = 0;
  std::vector<Control<Mc>> cvals_;
  std::vector<double> Jn_, Ln_, Jc_, Lc_;
  std::vector<double> Jfold_;  ///< boundary lines: Jn_ with the lines folded in
  /// The differences along axis 0 of Jn_, Ln_, Jc_, Lc_ and Jfold_ (vector kernels only).
  std::vector<double> DJn_, DLn_, DJc_, DLc_, DJfold_;
  std::vector<Prep> prepared_;
  const Prep none_{};
  std::vector<unsigned char> veto_;
  std::vector<PointStore<PD, L>> pd_cache_;
  std::unique_ptr<ThreadPool> pool_;
  std::vector<std::unique_ptr<Work>> work_;
  /// The vector kernels' look-ups of the non-uniform axes, and their loop constants.
  const std::array<AxisLookup, N> lookups_ = axis_lookups(g_);
  const SimdAxes<N> simd_axes_ = simd_axes_of(g_, opt_.out_of_grid == OutOfGrid::clamp, lookups_);
};

}  // namespace dpems::detail
