#pragma once
// The reference HEV's study-C model (hev::SocTempModel) written as a vector step, as a user
// would from docs/concepts.md "The vector step": the same prepare, the battery's V_oc and R
// tables as dpems::simd tables (the reference pack's breakpoints are uniform), the per-state
// part as a template over the number type. For BM_KernelCV (bench_backward.cpp): does the
// vector form beat the tuned point-split form of the reference model? (docs/performance.md)

#include <dpems/dpems.hpp>
#include <dpems/simd.hpp>

namespace bench {

template <std::size_t C = 1>
struct ReferenceSocTempV {
  static constexpr std::size_t state_dim = 2, control_dim = C;
  using Exogenous = dpems::hev::CycleStage;
  using Prepared = dpems::hev::detail::PreparedPowertrain;
  dpems::hev::ParallelHev hev;
  dpems::simd::UniformTable1D ocv, r_dis, r_chg;

  explicit ReferenceSocTempV(const dpems::hev::ParallelHev& h)
      : hev(h),
        ocv(h.battery.open_circuit_V.axis(), h.battery.open_circuit_V.values(), "V_oc"),
        r_dis(h.battery.r_discharge_ohm.axis(), h.battery.r_discharge_ohm.values(), "R_dis"),
        r_chg(h.battery.r_charge_ohm.axis(), h.battery.r_charge_ohm.values(), "R_chg") {}

  Prepared prepare(const dpems::Control<C>& u, const Exogenous& w,
                   const dpems::Stage& s) const noexcept {
    return dpems::hev::detail::prepare_powertrain<C>(hev, u, w, s);
  }
  template <class T>
  DPEMS_SIMD_INLINE dpems::simd::Result<2, T> step_prepared(const dpems::simd::State<2, T>& x,
                                                            const Prepared& p,
                                                            const dpems::Stage& s) const noexcept {
    namespace ds = dpems::simd;
    const double P = p.motor_power_W;
    const bool dis = P > 0;  // per control: which resistance table
    const T V = ocv(x[0]);
    const T R = dis ? r_dis(x[0]) : r_chg(x[0]);
    const T disc = V * V - (4.0 * P) * R;
    const T I = (V - ds::sqrt(ds::max(disc, 0.0))) / (2.0 * R);
    const T Is = (dis ? 1.0 : hev.battery.charge_efficiency) * I;
    const auto& th = hev.thermal;
    const T removed = th.alpha1_W_per_K() * x[1] + (th.alpha2_W_per_K() * th.inlet_temp_C[0] +
                                                    th.alpha3_W_per_K() * th.inlet_temp_C[1]);
    ds::Result<2, T> r;
    r.next[0] = x[0] - Is * (s.dt_s / hev.battery.capacity_As);
    r.next[1] = x[1] + (R * I * I - removed) * (s.dt_s / th.heat_capacity_J_per_K());
    r.cost = p.fuel_kg;
    r.feasible =
        (disc >= 0.0) && (Is <= hev.battery.max_discharge_A) && (Is >= -hev.battery.max_charge_A);
    return r;
  }
  template <class T>
  DPEMS_SIMD_INLINE dpems::simd::Result<2, T> step(const dpems::simd::State<2, T>& x,
                                                   const dpems::Control<C>& u, const Exogenous& w,
                                                   const dpems::Stage& s) const noexcept {
    const Prepared p = prepare(u, w, s);
    if (!p.feasible) return {.feasible = false};
    return step_prepared(x, p, s);
  }
};

}  // namespace bench
