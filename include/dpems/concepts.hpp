#pragma once
/// \file concepts.hpp
/// The model concepts. A model is a small struct:
///
/// \code
/// struct MyModel {
///   static constexpr std::size_t state_dim = 1;    // N
///   static constexpr std::size_t control_dim = 1;  // M
///   using Exogenous = double;                      // one sample per stage, any copyable type
///   dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u,
///                             const Exogenous& w, const dpems::Stage& s) const;
/// };
/// \endcode
///
/// Semantics (not checkable by the compiler, relied on by the engine):
/// - `step` is const, thread-safe and deterministic: the same arguments give the same result.
/// - infeasibility is reported by `feasible = false`, never by throwing;
/// - for a feasible result, `cost` and every `next[i]` are finite.
///
/// Optional parts, detected by the engine:
/// - split model (`SplitModel`): `using Prepared = ...;`, `Prepared prepare(u, w, s) const` for
///   the state-independent part, computed once per (stage, control), and
///   `StepResult<N> step_prepared(x, const Prepared&, s) const` for the per-state remainder.
///   If `Prepared` has a `bool feasible` member, a control with `feasible == false` is infeasible
///   for every state, in every pass (backward, forward, simulate), whatever `step` says.
///   `step_prepared(x, prepare(u, w, s), s)` must equal `step(x, u, w, s)`.
/// - point split (`PointSplitModel`): a split model may also compute a per-state-point part
///   once per (stage, point), reused for every control (`point_data` / `step_point`); once per
///   point for the whole solve when `point_data(x)` takes no stage (`StageFreePointData`).
/// - `double terminal_cost(const State<N>&) const` — added to the cost at the final stage.
/// - signals (`HasSignals`): `static constexpr std::array<std::string_view, K> signal_names` and
///   `std::array<double, K> signals(x, u, w, s) const`, recorded along the forward trajectory.

#include <array>
#include <concepts>
#include <cstddef>
#include <string_view>
#include <type_traits>

#include "dpems/grid.hpp"

namespace dpems {

/// What the model is told about the current stage.
struct Stage {
  std::size_t index = 0;  ///< k in [0, count)
  std::size_t count = 0;  ///< number of stages (the horizon N)
  double dt_s = 1.0;      ///< duration of the stage in seconds
};

/// Result of one model step.
template <std::size_t N>
struct StepResult {
  State<N> next{};       ///< state at the start of the next stage
  double cost = 0.0;     ///< stage cost
  bool feasible = true;  ///< false: this (state, control) is not allowed
};

namespace detail {
template <class M>
concept HasStateDim = requires {
  { M::state_dim } -> std::convertible_to<std::size_t>;
}
&&(M::state_dim >= 1);

template <class M>
concept HasControlDim = requires {
  { M::control_dim } -> std::convertible_to<std::size_t>;
}
&&(M::control_dim >= 1);

template <class M>
concept HasExogenous = requires {
  typename M::Exogenous;
}
&&std::is_copy_constructible_v<typename M::Exogenous>;

template <class M>
concept HasStep = requires(const M& m, const State<M::state_dim>& x,
                           const Control<M::control_dim>& u, const typename M::Exogenous& w,
                           const Stage& s) {
  { m.step(x, u, w, s) } -> std::same_as<StepResult<M::state_dim>>;
};
}  // namespace detail

/// A DP model: dimensions, exogenous type and a const `step`.
template <class M>
concept Model = detail::HasStateDim<M> && detail::HasControlDim<M> && detail::HasExogenous<M> &&
    detail::HasStep<M>;

/// A model that splits off its state-independent part (DynaProg's "split model").
template <class M>
concept SplitModel = Model<M> && requires {
  typename M::Prepared;
} && requires(const M& m, const State<M::state_dim>& x, const Control<M::control_dim>& u,
              const typename M::Exogenous& w, const Stage& s, const typename M::Prepared& p) {
  { m.prepare(u, w, s) } -> std::same_as<typename M::Prepared>;
  { m.step_prepared(x, p, s) } -> std::same_as<StepResult<M::state_dim>>;
};

/// A split model that also splits off a per-(stage, state point) part reused for every control
/// (e.g. V_oc(SOC) and R(SOC)): `using PointData = ...;`, `PointData point_data(x, s) const`
/// (or `point_data(x)`, see StageFreePointData) and `StepResult<N> step_point(x, const
/// PointData&, const Prepared&, s) const`, which must equal `step_prepared(x, prepared, s)`.
template <class M>
concept PointSplitModel = SplitModel<M> && requires {
  typename M::PointData;
} && requires(const M& m, const State<M::state_dim>& x, const Stage& s,
              const typename M::Prepared& p, const typename M::PointData& d) {
  { m.step_point(x, d, p, s) } -> std::same_as<StepResult<M::state_dim>>;
} &&(
    requires(const M& m, const State<M::state_dim>& x, const Stage& s) {
      { m.point_data(x, s) } -> std::same_as<typename M::PointData>;
    } ||
    requires(const M& m, const State<M::state_dim>& x) {
      { m.point_data(x) } -> std::same_as<typename M::PointData>;
    });

/// A point-split model whose per-point part does not depend on the stage: `point_data(x)`
/// without a Stage. The engine computes it once per grid point for the whole backward pass
/// instead of once per stage and point.
template <class M>
concept StageFreePointData = PointSplitModel<M> &&
    requires(const M& m, const State<M::state_dim>& x) {
  { m.point_data(x) } -> std::same_as<typename M::PointData>;
};

/// A model with a terminal cost g_N(x_N).
template <class M>
concept HasTerminalCost = Model<M> && requires(const M& m, const State<M::state_dim>& x) {
  { m.terminal_cost(x) } -> std::convertible_to<double>;
};

/// A model that reports named per-stage signals along the forward trajectory.
template <class M>
concept HasSignals = Model<M> && requires {
  M::signal_names;
} && requires(const M& m, const State<M::state_dim>& x, const Control<M::control_dim>& u,
              const typename M::Exogenous& w, const Stage& s) {
  { m.signals(x, u, w, s) } -> std::same_as<std::array<double, M::signal_names.size()>>;
};

/// True when a prepared value can veto its control for all states.
template <class P>
concept HasPreparedFeasible = requires(const P& p) {
  { p.feasible } -> std::convertible_to<bool>;
};

/// The form in which the engine evaluates a model (docs/concepts.md).
enum class ModelForm {
  plain,        ///< `step(x, u, w, s)` for every (stage, point, control)
  split,        ///< `prepare` once per (stage, control), `step_prepared` per point
  point_split,  ///< `prepare` per (stage, control), `point_data` per point, `step_point` per arc
};

/// "plain", "split" or "point_split".
inline const char* to_string(ModelForm f) noexcept {
  return f == ModelForm::plain ? "plain" : (f == ModelForm::split ? "split" : "point_split");
}

/// A model that opts out of the split forms although it has members named like them:
/// `static constexpr bool plain_model = true;`.
template <class M>
concept PlainOptOut = requires {
  { M::plain_model } -> std::convertible_to<bool>;
}
&&static_cast<bool>(M::plain_model);

/// The richest form a model offers (plain for an opted-out model).
template <class M>
constexpr ModelForm form_of() noexcept {
  if constexpr (!PlainOptOut<M> && PointSplitModel<M>)
    return ModelForm::point_split;
  else if constexpr (!PlainOptOut<M> && SplitModel<M>)
    return ModelForm::split;
  else
    return ModelForm::plain;
}

namespace detail {
// Members named like the split forms: a model that has any of them means to be split, and gets
// a message naming the broken requirement instead of a silent (and slower) plain evaluation.
template <class M>
concept NamesSplit = requires {
  typename M::Prepared;
}
|| requires { &M::prepare; }
|| requires { &M::step_prepared; };
template <class M>
concept NamesPointSplit = requires {
  typename M::PointData;
}
|| requires { &M::point_data; }
|| requires { &M::step_point; };
template <class T>
concept Storable = std::is_default_constructible_v<T> && std::is_copy_constructible_v<T> &&
    std::is_copy_assignable_v<T>;
template <class M>
concept HasPrepare = requires(const M& m, const Control<M::control_dim>& u,
                              const typename M::Exogenous& w, const Stage& s) {
  { m.prepare(u, w, s) } -> std::same_as<typename M::Prepared>;
};
template <class M>
concept HasStepPrepared = requires(const M& m, const State<M::state_dim>& x, const Stage& s,
                                   const typename M::Prepared& p) {
  { m.step_prepared(x, p, s) } -> std::same_as<StepResult<M::state_dim>>;
};
template <class M>
concept HasPointData = requires(const M& m, const State<M::state_dim>& x, const Stage& s) {
  { m.point_data(x, s) } -> std::same_as<typename M::PointData>;
}
|| requires(const M& m, const State<M::state_dim>& x) {
  { m.point_data(x) } -> std::same_as<typename M::PointData>;
};
template <class M>
concept HasStepPoint = requires(const M& m, const State<M::state_dim>& x, const Stage& s,
                                const typename M::Prepared& p, const typename M::PointData& d) {
  { m.step_point(x, d, p, s) } -> std::same_as<StepResult<M::state_dim>>;
};

/// The split and point-split requirements, one message each (a model of the Model concept).
template <class M>
constexpr bool check_split() {
  if constexpr (NamesSplit<M> || NamesPointSplit<M>) {
    static_assert(
        requires { typename M::Prepared; },
        "dpems::SplitModel: the model has split members (prepare, step_prepared, "
        "PointData, point_data or step_point) but no type `Prepared` (the "
        "per-(stage, control) part); add it, or declare `static constexpr bool "
        "plain_model = true;` to be evaluated through `step` alone");
    if constexpr (requires { typename M::Prepared; }) {
      static_assert(Storable<typename M::Prepared>,
                    "dpems::SplitModel: `Prepared` must be default-constructible and copyable "
                    "(the engine keeps one per control)");
      static_assert(HasPrepare<M>,
                    "dpems::SplitModel: the model needs `Prepared prepare(const "
                    "Control<control_dim>&, const Exogenous&, const Stage&) const` (is it "
                    "const? are the argument types and their order right?)");
      static_assert(HasStepPrepared<M>,
                    "dpems::SplitModel: the model needs `StepResult<state_dim> step_prepared(const "
                    "State<state_dim>&, const Prepared&, const Stage&) const` (is it const? are "
                    "the argument types and their order right?)");
    }
  }
  if constexpr (NamesPointSplit<M>) {
    static_assert(
        requires { typename M::PointData; },
        "dpems::PointSplitModel: the model has `point_data` or `step_point` but no "
        "type `PointData` (the per-state-point part)");
    if constexpr (
        requires { typename M::PointData; } && requires { typename M::Prepared; }) {
      static_assert(Storable<typename M::PointData>,
                    "dpems::PointSplitModel: `PointData` must be default-constructible and "
                    "copyable (the engine keeps one per grid point of a segment)");
      static_assert(HasPointData<M>,
                    "dpems::PointSplitModel: the model needs `PointData point_data(const "
                    "State<state_dim>&, const Stage&) const` or `PointData point_data(const "
                    "State<state_dim>&) const`");
      static_assert(HasStepPoint<M>,
                    "dpems::PointSplitModel: the model needs `StepResult<state_dim> "
                    "step_point(const State<state_dim>&, const PointData&, const Prepared&, const "
                    "Stage&) const` (is it const? are the argument types and their order right?)");
    }
  }
  return true;
}
}  // namespace detail

/// Compile-time check with one plain-English message per broken requirement. Used by `Problem`
/// so that a wrong model fails to compile with a message naming what is missing.
template <class M>
constexpr bool check_model() {
  static_assert(detail::HasStateDim<M>,
                "dpems::Model: the model needs `static constexpr std::size_t state_dim` >= 1 "
                "(the number of state variables)");
  static_assert(detail::HasControlDim<M>,
                "dpems::Model: the model needs `static constexpr std::size_t control_dim` >= 1 "
                "(the number of control variables)");
  static_assert(detail::HasExogenous<M>,
                "dpems::Model: the model needs a copyable type `Exogenous` (the per-stage input; "
                "use `struct None {};` if there is none)");
  if constexpr (detail::HasStateDim<M> && detail::HasControlDim<M> && detail::HasExogenous<M>) {
    static_assert(detail::HasStep<M>,
                  "dpems::Model: the model needs `StepResult<state_dim> step(const "
                  "State<state_dim>&, const Control<control_dim>&, const Exogenous&, const "
                  "Stage&) const`");
    if constexpr (detail::HasStep<M> && !PlainOptOut<M>) (void)detail::check_split<M>();
  }
  return Model<M>;
}

}  // namespace dpems
