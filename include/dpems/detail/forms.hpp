#pragma once
/// \file detail/forms.hpp
/// The model forms (plain, split, point-split) adapted into one arc evaluation. Every pass
/// evaluates a (state, control) arc through `step_in_form` (the backward kernels, per point) or
/// `evaluate_arc` (the forward passes, the boundary lines, `simulate`), so a control vetoed by
/// its prepared part is infeasible everywhere, whatever the model's `step` says.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "dpems/concepts.hpp"
#include "dpems/options.hpp"

namespace dpems::detail {

/// Points per task of the backward pass (a segment of the contiguous axis).
inline constexpr std::size_t segment_length = 256;

/// The level set's rule for a point that cannot reach the target takes the control of smallest
/// level; levels within this much of the running smallest (normalised units, a few thousand
/// ulps of 1) are a tie, which the cheaper control wins. Exact ties are common (a level that
/// does not depend on the state the controls move, next states clamped to an edge), and rounding
/// would break them differently in each kernel (docs/theory.md, "Ties under rounding").
inline constexpr double level_tie = 1e-12;

/// Stage-independent data of a control: the model's `Prepared` for split models, nothing else.
template <class M>
struct PreparedOf {
  struct None {};
  using type = None;
};
template <class M>
requires(form_of<M>() != ModelForm::plain) struct PreparedOf<M> {
  using type = typename M::Prepared;
};

/// Point data of a point-split model (nothing otherwise).
template <class M>
struct PointDataOf {
  struct None {};
  using type = None;
};
template <class M>
requires(form_of<M>() == ModelForm::point_split) struct PointDataOf<M> {
  using type = typename M::PointData;
};

template <class M>
using PreparedT = typename PreparedOf<M>::type;
template <class M>
using PointDataT = typename PointDataOf<M>::type;

/// The form the engine runs for model M with these options (`use_split = false`: plain).
template <class M>
constexpr ModelForm form_for(const Options& opt) noexcept {
  return opt.use_split ? form_of<M>() : ModelForm::plain;
}

/// True when the prepared part of a control vetoes it for every state.
template <class P>
constexpr bool vetoed(const P& prep) noexcept {
  if constexpr (HasPreparedFeasible<P>)
    return !static_cast<bool>(prep.feasible);
  else
    return (void)prep, false;
}

/// The model's point data at x (stage-free point data ignore the stage).
template <class M>
PointDataT<M> point_data_of(const M& m, const State<M::state_dim>& x, const Stage& s) {
  if constexpr (form_of<M>() != ModelForm::point_split) {
    return (void)m, (void)x, (void)s, PointDataT<M>{};
  } else if constexpr (StageFreePointData<M>) {
    return (void)s, m.point_data(x);
  } else {
    return m.point_data(x, s);
  }
}

/// One arc in form F, with the control's prepared part `prep` (split forms) and the point's data
/// `pd` (point split) already computed; the caller has honoured the veto.
template <ModelForm F, class M>
inline StepResult<M::state_dim> step_in_form(const M& m, const State<M::state_dim>& x,
                                             const Control<M::control_dim>& u,
                                             const typename M::Exogenous& w, const Stage& s,
                                             const PreparedT<M>& prep, const PointDataT<M>& pd) {
  if constexpr (F == ModelForm::point_split)
    return (void)u, (void)w, m.step_point(x, pd, prep, s);
  else if constexpr (F == ModelForm::split)
    return (void)u, (void)w, (void)pd, m.step_prepared(x, prep, s);
  else
    return (void)prep, (void)pd, m.step(x, u, w, s);
}

/// The arc (x, u) at stage s of a split model in the form the engine runs, with u's prepared
/// part `prep` (already computed): vetoed, or the step in that form.
template <class M>
StepResult<M::state_dim> evaluate_prepared(const M& m, ModelForm form, const State<M::state_dim>& x,
                                           const Control<M::control_dim>& u,
                                           const typename M::Exogenous& w, const Stage& s,
                                           const PreparedT<M>& prep) {
  if constexpr (form_of<M>() != ModelForm::plain) {
    if (vetoed(prep)) return {.next = {}, .cost = 0.0, .feasible = false};
    if (form == ModelForm::point_split)
      return step_in_form<form_of<M>()>(m, x, u, w, s, prep, point_data_of(m, x, s));
    if (form == ModelForm::split)
      return step_in_form<ModelForm::split>(m, x, u, w, s, prep, PointDataT<M>{});
  }
  (void)form, (void)prep;
  return m.step(x, u, w, s);
}

/// The arc (x, u) at stage s in the form the engine runs: the veto of a split model's prepared
/// part applies in every form (also with `use_split = false`).
template <class M>
StepResult<M::state_dim> evaluate_arc(const M& m, ModelForm form, const State<M::state_dim>& x,
                                      const Control<M::control_dim>& u,
                                      const typename M::Exogenous& w, const Stage& s) {
  if constexpr (form_of<M>() != ModelForm::plain)
    return evaluate_prepared(m, form, x, u, w, s, m.prepare(u, w, s));
  else
    return (void)form, m.step(x, u, w, s);
}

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

/// Point t of a point store's words (see PointStore), read through a restrict pointer so that
/// the vectorised loops see contiguous, unaliased loads.
template <class D, std::size_t L>
inline D point_from_words(const std::uint64_t* __restrict w, std::size_t t) noexcept {
  constexpr std::size_t F = sizeof(D) / 8;
  std::uint64_t tmp[F];
  for (std::size_t f = 0; f < F; ++f) tmp[f] = w[f * L + t];
  D d;
  std::memcpy(&d, tmp, sizeof(D));
  return d;
}

/// The point-split model at point t of a segment, with the point's data from the store.
template <class M, class D, class P>
inline StepResult<M::state_dim> step_at(const M& m, const State<M::state_dim>& x,
                                        const PointStore<D, segment_length>& store, std::size_t t,
                                        const P& prep, const Stage& st) {
  if constexpr (PointStore<D, segment_length>::soa)
    return m.step_point(x, point_from_words<D, segment_length>(&store.w[0][0], t), prep, st);
  else
    return m.step_point(x, store.aos[t], prep, st);
}

}  // namespace dpems::detail
