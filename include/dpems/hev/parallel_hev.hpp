#pragma once
/// \file hev/parallel_hev.hpp
/// The reference parallel HEV (docs/hev.md) and its DP models:
/// - `SocModel<C>`: state SOC (study A);
/// - `SocTempModel<C>`: states (SOC, battery temperature in deg C) (studies B and C);
/// - `SocTempCoupledModel<C>`: (SOC, theta) with temperature-dependent V_oc and R (beyond the
///   paper).
/// C = 1: the control is the torque split u in [-1, 1] and the gear comes from the cycle;
/// C = 2: the controls are (u, gear) and the DP picks the gear too (mark axis 1 discrete).
///
/// Every model is a split model: the powertrain (wheel torque, gear, engine and motor maps) is
/// evaluated once per (stage, control) in `prepare`; `step_prepared` runs only the battery.

#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "dpems/concepts.hpp"
#include "dpems/hev/components.hpp"
#include "dpems/hev/cycle.hpp"

namespace dpems::hev {

/// The powertrain operating point of one (stage, control).
struct Powertrain {
  /// False: the point is infeasible.
  bool feasible = true;
  /// Engaged gear.
  int gear = 0;
  double wheel_torque_Nm = 0;    ///< wheel torque (N m)
  double wheel_speed_rad_s = 0;  ///< wheel speed (rad/s)
  double crank_speed_rad_s = 0;  ///< engine = motor speed
  double crank_torque_Nm = 0;    ///< demand at the crankshaft after the transmission
  double total_torque_Nm = 0;    ///< crank demand + drag and inertia torques
  double engine_torque_Nm = 0;   ///< engine torque (N m)
  double motor_torque_Nm = 0;    ///< motor torque (N m)
  double brake_torque_Nm = 0;    ///< friction brake at the crankshaft, >= 0
  double motor_power_W = 0;      ///< electric power drawn by the motor (< 0 recuperating)
  /// Fuel mass flow (kg/s).
  double fuel_rate_kg_s = 0;
};

/// The battery operating point of one (state, control).
struct BatteryPoint {
  /// False: the point is infeasible.
  bool feasible = true;
  double open_circuit_V = 0;  ///< open-circuit voltage (V)
  double resistance_ohm = 0;  ///< internal resistance used (ohm)
  double current_A = 0;       ///< terminal current (> 0 discharging)
  double soc_current_A = 0;   ///< coulombic-efficiency-weighted current that changes the SOC
  double heat_W = 0;          ///< R I^2
};

/// The reference parallel hybrid assembled from its components.
struct ParallelHev {
  /// Longitudinal dynamics.
  Vehicle vehicle;
  /// Gearbox and final drive.
  Transmission transmission;
  /// Combustion engine.
  Engine engine;
  /// Electric machine.
  Motor motor;
  /// Pack electrics.
  BatteryElectric battery;
  /// Pack thermal model.
  BatteryThermal thermal;

  /// Loads the maps from `<data_dir>/parallel_hev/` (engine.csv, motor_efficiency.csv,
  /// motor_max_torque.csv, battery_pack.csv); every other parameter keeps its default.
  static ParallelHev load(const std::string& data_dir) {
    const std::string d = data_dir + "/parallel_hev/";
    ParallelHev h;
    h.engine = Engine::from_csv(d + "engine.csv");
    h.motor = Motor::from_csv(d + "motor_efficiency.csv", d + "motor_max_torque.csv");
    h.battery = BatteryElectric::from_csv(d + "battery_pack.csv");
    return h;
  }

  /// |u - 1| at or below this counts as u = 1, electric only with the engine declutched (its
  /// drag not counted): a control interpolated from corners that all hold u = 1 may differ
  /// from 1 by rounding, and must not switch the physics.
  static constexpr double electric_only_tolerance = 1e-9;

  /// Torque split u at a stage of the cycle in gear `gear`.
  Powertrain powertrain(double u, int gear, const CycleStage& w) const noexcept {
    Powertrain p;
    p.gear = gear;
    const double r = transmission.ratio(gear);
    p.wheel_speed_rad_s = vehicle.wheel_speed_rad_s(w.speed_mps);
    p.wheel_torque_Nm = vehicle.wheel_torque_Nm(w.speed_mps, w.accel_mps2);
    const double w_c = r * p.wheel_speed_rad_s;
    const double dw_c = r * vehicle.wheel_accel_rad_s2(w.accel_mps2);
    p.crank_speed_rad_s = w_c;
    p.crank_torque_Nm = transmission.crank_torque_Nm(p.wheel_torque_Nm, gear);
    // the engine is declutched at u = 1; a blended control 1 -+ rounding counts as 1
    const bool electric_only = std::abs(u - 1.0) <= electric_only_tolerance;
    const double T_e0 = engine.drag_torque_Nm(w_c, dw_c);
    const double T_m0 = motor.inertia_kgm2 * dw_c;
    p.total_torque_Nm = (electric_only ? 0.0 : T_e0) + T_m0 + p.crank_torque_Nm;
    const double T = p.total_torque_Nm;
    if (w_c > 0) {
      p.engine_torque_Nm = T > 0 ? (1.0 - u) * T : 0.0;
      p.brake_torque_Nm = T > 0 ? 0.0 : -(1.0 - u) * T;
      p.motor_torque_Nm = u * T;
    }
    // A moving vehicle that needs traction but has no gear (or a gear without ratio) cannot
    // follow the cycle.
    if (w.speed_mps > 0 && r == 0.0 && p.wheel_torque_Nm > 0) p.feasible = false;
    if (T < 0 && p.motor_torque_Nm > 0) p.feasible = false;  // u < 0 while braking
    if (!engine.feasible(p.engine_torque_Nm, w_c)) p.feasible = false;
    if (!motor.feasible(p.motor_torque_Nm, w_c)) p.feasible = false;
    if (p.feasible) {
      p.motor_power_W = motor.electric_power_W(p.motor_torque_Nm, w_c);
      p.fuel_rate_kg_s = engine.fuel_rate_kg_s(p.engine_torque_Nm, w_c);
    }
    return p;
  }

  /// Battery at SOC delivering electric power P (SOC-dependent electrics).
  BatteryPoint battery_point(double soc, double P_W) const noexcept {
    BatteryPoint b;
    b.open_circuit_V = battery.open_circuit_V(soc);
    b.resistance_ohm = P_W > 0 ? battery.r_discharge_ohm(soc) : battery.r_charge_ohm(soc);
    return finish(b, P_W, battery.charge_efficiency, battery.max_discharge_A, battery.max_charge_A);
  }

  /// Completes a battery point from V_oc and R (shared by the SOC- and temperature-dependent
  /// electrics).
  static BatteryPoint finish(BatteryPoint b, double P_W, double charge_efficiency,
                             double max_discharge_A, double max_charge_A) noexcept {
    return finish(b, P_W, 0.5 / b.resistance_ohm, charge_efficiency, max_discharge_A, max_charge_A);
  }
  /// The same with 1 / (2 R) given (precomputed per state point: no division per control).
  static BatteryPoint finish(BatteryPoint b, double P_W, double half_inv_r,
                             double charge_efficiency, double max_discharge_A,
                             double max_charge_A) noexcept {
    // Branch-free, so that the engine's per-point loop can be vectorised: an undeliverable
    // power (V_oc^2 < 4 R P) only clears `feasible`.
    const double disc = b.open_circuit_V * b.open_circuit_V - 4.0 * b.resistance_ohm * P_W;
    const bool deliverable = disc >= 0;
    const double root = std::sqrt(deliverable ? disc : 0.0);
    b.current_A = (b.open_circuit_V - root) * half_inv_r;
    b.soc_current_A = (P_W > 0 ? 1.0 : charge_efficiency) * b.current_A;
    b.heat_W = b.resistance_ohm * b.current_A * b.current_A;
    b.feasible =
        deliverable & (b.soc_current_A <= max_discharge_A) & (b.soc_current_A >= -max_charge_A);
    return b;
  }
};

/// Signal names shared by the HEV models (units in the names).
inline constexpr std::array<std::string_view, 12> hev_signal_names{"gear",
                                                                   "wheel_torque_Nm",
                                                                   "crank_speed_rad_s",
                                                                   "engine_torque_Nm",
                                                                   "motor_torque_Nm",
                                                                   "brake_torque_Nm",
                                                                   "motor_power_W",
                                                                   "battery_current_A",
                                                                   "battery_soc_current_A",
                                                                   "battery_heat_W",
                                                                   "fuel_rate_kg_s",
                                                                   "open_circuit_V"};

namespace detail {
inline std::array<double, 12> signals_of(const Powertrain& p, const BatteryPoint& b) {
  return {static_cast<double>(p.gear),
          p.wheel_torque_Nm,
          p.crank_speed_rad_s,
          p.engine_torque_Nm,
          p.motor_torque_Nm,
          p.brake_torque_Nm,
          p.motor_power_W,
          b.current_A,
          b.soc_current_A,
          b.heat_W,
          p.fuel_rate_kg_s,
          b.open_circuit_V};
}

/// Gear of a control: from the cycle (C = 1) or the control's second entry (C = 2).
template <std::size_t C>
int gear_of(const Control<C>& u, const CycleStage& w) noexcept {
  if constexpr (C == 1) {
    (void)u;
    return w.gear;
  } else {
    return static_cast<int>(std::lround(u[1]));
  }
}

/// What `prepare` hands to the per-state remainder.
struct PreparedPowertrain {
  bool feasible = true;
  double motor_power_W = 0;
  double fuel_kg = 0;  ///< stage cost
};

template <std::size_t C>
PreparedPowertrain prepare_powertrain(const ParallelHev& hev, const Control<C>& u,
                                      const CycleStage& w, const Stage& s) noexcept {
  const Powertrain p = hev.powertrain(u[0], gear_of<C>(u, w), w);
  return {p.feasible, p.motor_power_W, p.fuel_rate_kg_s * s.dt_s};
}
/// Per-state-point battery data of the reference pack, reused for every control: stage-free
/// (the models' `point_data(x)` takes no stage), so the engine computes it once per grid point
/// for the whole solve. Plain doubles: the engine stores them as structure of arrays, which its
/// point loop reads without transposes.
struct BatteryPointData {
  double open_circuit_V;
  double r_discharge_ohm, r_charge_ohm;
  double half_inv_r_discharge, half_inv_r_charge;  ///< 1 / (2 R)
  double heat_removed_W;                           ///< cooling at the point's temperature
};

/// Point data from a point's V_oc, resistances and cooling (the 1/(2R) are derived here).
inline BatteryPointData battery_point_data(double voc, double r_dis, double r_chg,
                                           double heat_removed_W) noexcept {
  return {voc, r_dis, r_chg, 0.5 / r_dis, 0.5 / r_chg, heat_removed_W};
}

/// Point data of the reference pack (SOC tables).
inline BatteryPointData battery_point_data(const ParallelHev& h, double soc,
                                           double heat_removed_W) noexcept {
  return battery_point_data(h.battery.open_circuit_V(soc), h.battery.r_discharge_ohm(soc),
                            h.battery.r_charge_ohm(soc), heat_removed_W);
}

/// What the DP step needs of the battery at a point for the motor power of a prepared control.
struct BatteryFlow {
  double soc_current_A;   ///< coulombic-efficiency-weighted current that changes the SOC
  double heat_W;          ///< R I^2
  double heat_removed_W;  ///< cooling at the point's temperature
  bool feasible;
};

/// The battery at a point for the motor power of a prepared control, with the pack's charge
/// efficiency and current limits: the same formulas as `ParallelHev::finish`, written flat (no
/// table look-up, no division, no struct copies) so that the engine's per-point loop vectorises.
inline BatteryFlow battery_at(const BatteryPointData& d, double P_W, double efficiency,
                              double max_dis, double max_chg) noexcept {
  const bool dis = P_W > 0;
  // both values loaded, then picked with a bit mask: a ternary lets GCC turn the pair of
  // loads into a load from a selected address, which its vectoriser rejects
  const std::uint64_t mask = dis ? ~std::uint64_t{0} : std::uint64_t{0};
  const auto pick = [mask](double a, double b) {
    return std::bit_cast<double>((std::bit_cast<std::uint64_t>(a) & mask) |
                                 (std::bit_cast<std::uint64_t>(b) & ~mask));
  };
  const double R = pick(d.r_discharge_ohm, d.r_charge_ohm);
  const double half_inv_r = pick(d.half_inv_r_discharge, d.half_inv_r_charge);
  const double V = d.open_circuit_V;
  const double disc = V * V - 4.0 * R * P_W;
  const bool deliverable = disc >= 0;
  const double current = (V - std::sqrt(deliverable ? disc : 0.0)) * half_inv_r;
  const double soc_current = (dis ? 1.0 : efficiency) * current;
  const bool ok = deliverable & (soc_current <= max_dis) & (soc_current >= -max_chg);
  return {soc_current, R * current * current, d.heat_removed_W, ok};
}

/// The (SOC, theta) step of a prepared control from the battery flow at the point: SOC by the
/// coulombic current over `capacity_As`, theta by the thermal Euler step (heat generated minus
/// removed over the pack's heat capacity).
inline StepResult<2> soc_temp_step(const ParallelHev& h, const State<2>& x, const BatteryFlow& b,
                                   const PreparedPowertrain& p, const Stage& s,
                                   double capacity_As) noexcept {
  StepResult<2> r;
  r.feasible = p.feasible & b.feasible;
  r.next[0] = x[0] - b.soc_current_A * (s.dt_s / capacity_As);
  r.next[1] = x[1] + (b.heat_W - b.heat_removed_W) * (s.dt_s / h.thermal.heat_capacity_J_per_K());
  r.cost = p.fuel_kg;
  return r;
}

/// The same with the reference pack's efficiency and current limits.
inline BatteryFlow battery_at(const ParallelHev& h, const BatteryPointData& d,
                              double P_W) noexcept {
  const BatteryElectric& e = h.battery;  // (loaded unconditionally: no masked loads)
  return battery_at(d, P_W, e.charge_efficiency, e.max_discharge_A, e.max_charge_A);
}
}  // namespace detail

/// Study A: state SOC; stage cost = fuel mass (kg).
template <std::size_t C = 1>
struct SocModel {
  static_assert(C == 1 || C == 2, "SocModel: C is 1 (u) or 2 (u, gear)");
  /// Number of states.
  static constexpr std::size_t state_dim = 1;
  /// Number of controls.
  static constexpr std::size_t control_dim = C;
  /// Per-stage input: the cycle stage.
  using Exogenous = CycleStage;
  /// State-independent part of a step.
  using Prepared = detail::PreparedPowertrain;
  /// Names of the recorded signals.
  static constexpr auto signal_names = hev_signal_names;

  /// The vehicle.
  ParallelHev hev;

  /// Per-grid-point battery data.
  using PointData = detail::BatteryPointData;

  /// The powertrain of control u at stage w (once per stage and control).
  Prepared prepare(const Control<C>& u, const CycleStage& w, const Stage& s) const noexcept {
    return detail::prepare_powertrain<C>(hev, u, w, s);
  }
  /// (no Stage: the engine computes it once per grid point for the whole solve)
  PointData point_data(const State<1>& x) const noexcept {
    return detail::battery_point_data(hev, x[0], 0.0);
  }
  /// The battery step of a prepared control at a grid point.
  StepResult<1> step_point(const State<1>& x, const PointData& d, const Prepared& p,
                           const Stage& s) const noexcept {
    const detail::BatteryFlow b = detail::battery_at(hev, d, p.motor_power_W);
    StepResult<1> r;
    r.feasible = p.feasible & b.feasible;
    // (dt / capacity is loop-invariant: no division per evaluation)
    r.next[0] = x[0] - b.soc_current_A * (s.dt_s / hev.battery.capacity_As);
    r.cost = p.fuel_kg;
    return r;
  }
  /// `step_point` with the point data computed here.
  StepResult<1> step_prepared(const State<1>& x, const Prepared& p, const Stage& s) const noexcept {
    return step_point(x, point_data(x), p, s);
  }
  /// The whole step: `prepare`, then `step_prepared`.
  StepResult<1> step(const State<1>& x, const Control<C>& u, const CycleStage& w,
                     const Stage& s) const noexcept {
    return step_prepared(x, prepare(u, w, s), s);
  }
  /// Signals along a trajectory.
  std::array<double, 12> signals(const State<1>& x, const Control<C>& u, const CycleStage& w,
                                 const Stage&) const {
    const Powertrain p = hev.powertrain(u[0], detail::gear_of<C>(u, w), w);
    return detail::signals_of(p, hev.battery_point(x[0], p.motor_power_W));
  }
};

/// Studies B and C: states (SOC, theta in deg C) with the two-channel thermal model.
template <std::size_t C = 1>
struct SocTempModel {
  static_assert(C == 1 || C == 2, "SocTempModel: C is 1 (u) or 2 (u, gear)");
  /// Number of states.
  static constexpr std::size_t state_dim = 2;
  /// Number of controls.
  static constexpr std::size_t control_dim = C;
  /// Per-stage input: the cycle stage.
  using Exogenous = CycleStage;
  /// State-independent part of a step.
  using Prepared = detail::PreparedPowertrain;
  /// Names of the recorded signals.
  static constexpr auto signal_names = hev_signal_names;

  /// The vehicle.
  ParallelHev hev;

  /// Per-grid-point battery data.
  using PointData = detail::BatteryPointData;

  /// The powertrain of control u at stage w (once per stage and control).
  Prepared prepare(const Control<C>& u, const CycleStage& w, const Stage& s) const noexcept {
    return detail::prepare_powertrain<C>(hev, u, w, s);
  }
  /// (no Stage: the engine computes it once per grid point for the whole solve)
  PointData point_data(const State<2>& x) const noexcept {
    return detail::battery_point_data(hev, x[0], hev.thermal.heat_removed_W(x[1]));
  }
  /// The battery step of a prepared control at a grid point.
  StepResult<2> step_point(const State<2>& x, const PointData& d, const Prepared& p,
                           const Stage& s) const noexcept {
    return detail::soc_temp_step(hev, x, detail::battery_at(hev, d, p.motor_power_W), p, s,
                                 hev.battery.capacity_As);
  }
  /// `step_point` with the point data computed here.
  StepResult<2> step_prepared(const State<2>& x, const Prepared& p, const Stage& s) const noexcept {
    return step_point(x, point_data(x), p, s);
  }
  /// The whole step: `prepare`, then `step_prepared`.
  StepResult<2> step(const State<2>& x, const Control<C>& u, const CycleStage& w,
                     const Stage& s) const noexcept {
    return step_prepared(x, prepare(u, w, s), s);
  }
  /// Signals along a trajectory.
  std::array<double, 12> signals(const State<2>& x, const Control<C>& u, const CycleStage& w,
                                 const Stage&) const {
    const Powertrain p = hev.powertrain(u[0], detail::gear_of<C>(u, w), w);
    return detail::signals_of(p, hev.battery_point(x[0], p.motor_power_W));
  }
};

/// (SOC, theta) with temperature-dependent electrics: V_oc(theta, SOC) and R(theta, SOC) of a
/// pack of 15 Ah cells (beyond the paper, which keeps them temperature-independent).
template <std::size_t C = 1>
struct SocTempCoupledModel {
  /// Number of states.
  static constexpr std::size_t state_dim = 2;
  /// Number of controls.
  static constexpr std::size_t control_dim = C;
  /// Per-stage input: the cycle stage.
  using Exogenous = CycleStage;
  /// State-independent part of a step.
  using Prepared = detail::PreparedPowertrain;
  /// Names of the recorded signals.
  static constexpr auto signal_names = hev_signal_names;

  /// The vehicle.
  ParallelHev hev;
  /// Temperature-dependent pack electrics.
  BatteryElectricByTemp pack;

  /// Battery at (SOC, theta) delivering P.
  BatteryPoint battery_point(double soc, double theta, double P_W) const noexcept {
    BatteryPoint b;
    b.open_circuit_V = pack.open_circuit_V.clamped(theta, soc);
    b.resistance_ohm =
        P_W > 0 ? pack.r_discharge_ohm.clamped(theta, soc) : pack.r_charge_ohm.clamped(theta, soc);
    return ParallelHev::finish(b, P_W, pack.charge_efficiency, pack.max_discharge_A,
                               pack.max_charge_A);
  }
  /// The powertrain of control u at stage w (once per stage and control).
  Prepared prepare(const Control<C>& u, const CycleStage& w, const Stage& s) const noexcept {
    return detail::prepare_powertrain<C>(hev, u, w, s);
  }
  /// Per-grid-point battery data.
  using PointData = detail::BatteryPointData;
  /// V_oc, R and 1/(2R) from the pack's (theta, SOC) tables, and the cooling at theta (no
  /// Stage: the engine computes it once per grid point for the whole solve).
  PointData point_data(const State<2>& x) const noexcept {
    const double soc = x[0], theta = x[1];
    return detail::battery_point_data(
        pack.open_circuit_V.clamped(theta, soc), pack.r_discharge_ohm.clamped(theta, soc),
        pack.r_charge_ohm.clamped(theta, soc), hev.thermal.heat_removed_W(theta));
  }
  /// The battery step of a prepared control at a grid point.
  StepResult<2> step_point(const State<2>& x, const PointData& d, const Prepared& p,
                           const Stage& s) const noexcept {
    const detail::BatteryFlow b = detail::battery_at(d, p.motor_power_W, pack.charge_efficiency,
                                                     pack.max_discharge_A, pack.max_charge_A);
    return detail::soc_temp_step(hev, x, b, p, s, pack.capacity_As);
  }
  /// `step_point` with the point data computed here.
  StepResult<2> step_prepared(const State<2>& x, const Prepared& p, const Stage& s) const noexcept {
    return step_point(x, point_data(x), p, s);
  }
  /// The whole step: `prepare`, then `step_prepared`.
  StepResult<2> step(const State<2>& x, const Control<C>& u, const CycleStage& w,
                     const Stage& s) const noexcept {
    return step_prepared(x, prepare(u, w, s), s);
  }
  /// Signals along a trajectory.
  std::array<double, 12> signals(const State<2>& x, const Control<C>& u, const CycleStage& w,
                                 const Stage&) const {
    const Powertrain p = hev.powertrain(u[0], detail::gear_of<C>(u, w), w);
    return detail::signals_of(p, battery_point(x[0], x[1], p.motor_power_W));
  }
};

}  // namespace dpems::hev
