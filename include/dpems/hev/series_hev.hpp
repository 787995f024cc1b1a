#pragma once
/// \file hev/series_hev.hpp
/// A series hybrid: an engine-generator set charges the battery or feeds the traction motor,
/// which alone drives the wheels through a single final-drive ratio. The DP control is the
/// generator's electric power P_g; the states are SOC (`SeriesSocModel`) or SOC and battery
/// temperature (`SeriesSocTempModel`). Equations: docs/hev.md, "The series hybrid".
///
/// Both models are point-split models written like the parallel ones: `prepare` evaluates the
/// traction chain and the generator set once per (stage, control), `point_data` the battery's
/// V_oc, R and cooling once per grid point, and `step_point` is branch-free arithmetic;
/// `step_prepared` and `step` are defined through them, so the three forms agree bit for bit.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "dpems/concepts.hpp"
#include "dpems/error.hpp"
#include "dpems/hev/components.hpp"
#include "dpems/hev/cycle.hpp"
#include "dpems/hev/parallel_hev.hpp"
#include "dpems/hev/table.hpp"

namespace dpems::hev {

/// Engine-generator set: fuel mass flow as a function of the electric power it delivers.
///
/// P_g <= 0 means the set is off (no fuel); 0 < P_g <= max_power_W runs it on its operating
/// line, fuel rate = `fuel_rate_kg_s(P_g)` by linear interpolation in the table (which starts at
/// the smallest power the set delivers, `min_power_W`); powers between 0 and `min_power_W` or
/// above `max_power_W` are infeasible.
struct GenSet {
  Table1D fuel_rate_kg_s;  ///< fuel mass flow (kg/s) over electric power (W), both increasing
  std::vector<double> speed_rad_s;  ///< engine speed of each table point (NaN when not known)
  std::vector<double> torque_Nm;    ///< engine brake torque of each table point (NaN if unknown)

  /// Smallest electric power of the operating line (W).
  double min_power_W() const noexcept { return fuel_rate_kg_s.x_min(); }
  /// Largest electric power of the operating line (W).
  double max_power_W() const noexcept { return fuel_rate_kg_s.x_max(); }
  /// True when the set can deliver P_g: off (P_g <= 0) or on its operating line.
  bool feasible(double P_W) const noexcept {
    return P_W <= 0 || (P_W >= min_power_W() && P_W <= max_power_W());
  }
  /// Fuel mass flow at electric power P_g (0 when off; only meaningful when feasible).
  double fuel_kg_s(double P_W) const noexcept {
    return P_W > 0 ? fuel_rate_kg_s.clamped(P_W) : 0.0;
  }

  /// A set from a table of electric power (W, increasing, >= 0) and fuel rate (kg/s, >= 0);
  /// `name` appears in messages.
  static GenSet from_table(std::vector<double> power_W, std::vector<double> fuel_kg_s,
                           const std::string& name = "genset") {
    for (std::size_t i = 0; i < power_W.size(); ++i)
      if (!(power_W[i] >= 0))
        dpems::detail::fail_input(name, "electric powers >= 0 W",
                                  dpems::detail::num(power_W[i]) + " at index " + std::to_string(i),
                                  "the set delivers power; the off state is P_g = 0");
    for (std::size_t i = 0; i < fuel_kg_s.size(); ++i)
      if (!(fuel_kg_s[i] >= 0))
        dpems::detail::fail_input(
            name, "fuel rates >= 0 kg/s",
            dpems::detail::num(fuel_kg_s[i]) + " at index " + std::to_string(i),
            "fuel rates are in kg/s");
    GenSet g;
    g.speed_rad_s.assign(power_W.size(), std::nan(""));
    g.torque_Nm.assign(power_W.size(), std::nan(""));
    g.fuel_rate_kg_s = Table1D(std::move(power_W), std::move(fuel_kg_s), name);
    return g;
  }

  /// The optimal operating line of an engine (`Engine`: fuel = (T_b + T_drag(w)) w /
  /// (eta_e(w) H), T_b + T_drag(w) <= T_max(w), w >= idle) driving a generator (`Motor`: its
  /// efficiency map and torque limit, on the engine shaft): for each of `points` electric powers
  /// from `min_power_W` to the largest power any speed reaches, the speed (from a scan of
  /// `speed_steps` speeds over the engine's range) and torque of least fuel. The generator
  /// delivers P_g = eta_g(w, T_b) w T_b. `name` appears in messages.
  static GenSet operating_line(const Engine& e, const Motor& gen, std::size_t points = 51,
                               std::size_t speed_steps = 400, double min_power_W = 1000.0,
                               const std::string& name = "genset") {
    if (points < 2 || speed_steps < 2)
      dpems::detail::fail_input(name, "at least 2 power points and 2 speed steps",
                                std::to_string(points) + " and " + std::to_string(speed_steps), "");
    const double w_lo = std::max({e.idle_speed_rad_s, gen.efficiency.x_axis().lo(), 1e-9});
    const double w_hi = std::min(e.max_torque_Nm.x_max(), gen.efficiency.x_axis().hi());
    if (!(w_hi > w_lo))
      dpems::detail::fail_input(name, "an engine speed range that overlaps the generator map",
                                "engine " + dpems::detail::num(w_lo) + ".." +
                                    dpems::detail::num(e.max_torque_Nm.x_max()) +
                                    " rad/s, generator up to " +
                                    dpems::detail::num(gen.efficiency.x_axis().hi()),
                                "check the units of both maps (rad/s)");
    std::vector<double> ws(speed_steps);
    for (std::size_t i = 0; i < speed_steps; ++i)
      ws[i] = w_lo + (w_hi - w_lo) * static_cast<double>(i) / static_cast<double>(speed_steps - 1);
    // the efficiency is extrapolated outside the engine map's speeds: it must stay physical
    // over the scan (a steep first segment above idle would give negative fuel)
    for (double w : ws) {
      const double eta = e.efficiency(w);
      if (eta > 0 && eta <= 1) continue;
      dpems::detail::fail_input(
          name,
          "an engine efficiency in (0, 1] at every speed of the operating range " +
              dpems::detail::num(w_lo) + ".." + dpems::detail::num(w_hi) + " rad/s",
          dpems::detail::num(eta) + " at " + dpems::detail::num(w) +
              " rad/s, extrapolated beyond the engine map's speeds [" +
              dpems::detail::num(e.efficiency.x_min()) + ", " +
              dpems::detail::num(e.efficiency.x_max()) + "]",
          "add engine map rows that cover the speeds from idle to the map's top speed");
    }
    // brake torque limit at w: engine full load minus drag, generator limit and map edge
    const auto t_max = [&](double w) {
      return std::min({e.max_torque_Nm(w) - e.drag_Nm.clamped(w), gen.max_torque_Nm(w),
                       gen.efficiency.y_axis().hi()});
    };
    const auto power_at = [&](double w, double T) {
      return gen.efficiency(w, T) * w * T;  // generating: electric = eta w T
    };
    double p_max = 0;
    for (double w : ws) {
      const double T = t_max(w);
      if (T > 0) p_max = std::max(p_max, power_at(w, T));
    }
    if (!(p_max > min_power_W))
      dpems::detail::fail_input(name,
                                "an operating line above " + dpems::detail::num(min_power_W) + " W",
                                "a largest electric power of " + dpems::detail::num(p_max) + " W",
                                "check the engine's full-load torque and the generator's limit");
    GenSet g;
    std::vector<double> P(points), fuel(points);
    g.speed_rad_s.resize(points);
    g.torque_Nm.resize(points);
    for (std::size_t j = 0; j < points; ++j) {
      P[j] = min_power_W +
             (p_max - min_power_W) * static_cast<double>(j) / static_cast<double>(points - 1);
      double best = -1, best_w = 0, best_T = 0;
      for (double w : ws) {
        const double hi = t_max(w);
        if (!(hi > 0) || power_at(w, hi) < P[j]) continue;
        // P(T) = eta(w, T) w T increases with T on the map: bisection for P(T) = P_j
        double lo = 0, up = hi;
        for (int it = 0; it < 60; ++it) {
          const double mid = 0.5 * (lo + up);
          (power_at(w, mid) < P[j] ? lo : up) = mid;
        }
        const double T = up;
        const double f =
            (T + e.drag_Nm.clamped(w)) * w / (e.efficiency(w) * e.lower_heating_value_J_per_kg);
        if (best < 0 || f < best) {
          best = f;
          best_w = w;
          best_T = T;
        }
      }
      fuel[j] = best;
      g.speed_rad_s[j] = best_w;
      g.torque_Nm[j] = best_T;
    }
    g.fuel_rate_kg_s = Table1D(std::move(P), std::move(fuel), name + " operating line");
    return g;
  }
};

/// The series hybrid's parameters (defaults: docs/hev.md, "The series hybrid"; the vehicle file
/// data/vehicles/series-hybrid.json sets them all).
struct SeriesHev {
  /// Longitudinal dynamics.
  Vehicle vehicle;
  double final_drive_ratio = 7.0;        ///< wheel-to-motor ratio r (motor speed = r x wheel)
  double final_drive_efficiency = 0.97;  ///< eta_fd: input side driving, output side braking
  Motor motor;                           ///< traction motor (2-D efficiency map, torque limit)
  GenSet genset;                         ///< engine-generator set
  /// Pack electrics.
  BatteryElectric battery;
  /// Pack thermal model.
  BatteryThermal thermal;
  double auxiliary_power_W = 0.0;  ///< constant electric load on the battery (W)

  /// The traction chain at a stage: motor torque, speed and electric power. Regeneration is
  /// limited by the motor's torque limit (the friction brake takes the rest) and, per point, by
  /// the pack's charge limit (`detail::charge_limit`); a traction demand above the limit, or a
  /// motor speed outside the map, is infeasible.
  struct Traction {
    /// False: the point is infeasible.
    bool feasible = true;
    /// Wheel torque (N m).
    double wheel_torque_Nm = 0;
    /// Traction motor speed (rad/s).
    double motor_speed_rad_s = 0;
    /// Motor torque (N m).
    double motor_torque_Nm = 0;
    double brake_torque_Nm = 0;  ///< friction brake at the motor shaft, >= 0
    double motor_power_W = 0;    ///< electric power into the motor (< 0 recuperating)
  };

  /// Motor operating point for stage w (see `Traction`).
  Traction traction(const CycleStage& w) const noexcept {
    Traction t;
    const double r = final_drive_ratio;
    t.wheel_torque_Nm = vehicle.wheel_torque_Nm(w.speed_mps, w.accel_mps2);
    const double wm = r * vehicle.wheel_speed_rad_s(w.speed_mps);
    const double dwm = r * vehicle.wheel_accel_rad_s2(w.accel_mps2);
    t.motor_speed_rad_s = wm;
    if (!(wm > 0)) return t;  // standing still: no torque, no power
    const double Tw = t.wheel_torque_Nm;
    const double demand =
        (Tw > 0 ? Tw / r / final_drive_efficiency : Tw / r * final_drive_efficiency) +
        motor.inertia_kgm2 * dwm;
    const double limit = motor.max_torque_Nm(wm);
    const double Tm = demand < -limit ? -limit : demand;
    t.motor_torque_Nm = Tm;
    t.brake_torque_Nm = Tm - demand;  // >= 0
    t.feasible = motor.feasible(Tm, wm);
    if (t.feasible) t.motor_power_W = motor.electric_power_W(Tm, wm);
    return t;
  }
};

/// Signal names of the series models (units in the names).
inline constexpr std::array<std::string_view, 12> series_signal_names{
    "wheel_torque_Nm",       "motor_speed_rad_s", "motor_torque_Nm", "brake_torque_Nm",
    "motor_power_W",         "generator_power_W", "battery_power_W", "battery_current_A",
    "battery_soc_current_A", "battery_heat_W",    "fuel_rate_kg_s",  "open_circuit_V"};

namespace detail {
/// What `prepare` hands to the per-point remainder of a series model.
struct Prepared {
  bool feasible = true;          ///< false: the control is vetoed for every state of the stage
  double battery_power_W = 0.0;  ///< P_b = P_m + P_aux - P_g
  double fuel_kg = 0.0;          ///< stage cost: genset fuel rate x dt
  double regen_W = 0.0;          ///< electric power the motor recuperates (-P_m when < 0)
};

/// The pack's charge-current limit with the friction brake: where recuperation would charge
/// the pack beyond `max_charge_A`, the brake takes what the pack cannot, down to no
/// recuperation at all; the pack then charges at the limit. The terminal power at the limit is
/// V I - R I^2 = I (V - R I) with I = -max_charge_A / charge_efficiency; a power below it is a
/// current beyond the limit.
struct ChargeLimit {
  bool blended = false;        ///< the brake took some of the recuperation
  double battery_power_W = 0;  ///< the pack's power (the limit's when blended)
};
inline ChargeLimit charge_limit(const BatteryPointData& d, const Prepared& p,
                                const BatteryElectric& e) noexcept {
  const double i = -e.max_charge_A / e.charge_efficiency;
  const double p_lim = i * (d.open_circuit_V - d.r_charge_ohm * i);
  const bool blended = (p.battery_power_W < p_lim) & (p_lim - p.battery_power_W <= p.regen_W);
  return {blended, blended ? p_lim : p.battery_power_W};
}

/// The battery flow of a prepared control at a point, the friction brake taking recuperation
/// beyond the pack's charge limit (`charge_limit`). One flow computation at the power the pack
/// takes, its current then at the limit to rounding (which the limit's check allows for).
inline BatteryFlow series_flow(const BatteryPointData& d, const Prepared& p,
                               const BatteryElectric& e) noexcept {
  const ChargeLimit c = charge_limit(d, p, e);
  return battery_at(d, c.battery_power_W, e.charge_efficiency, e.max_discharge_A,
                    c.blended ? e.max_charge_A * (1 + 1e-9) : e.max_charge_A);
}

inline Prepared prepare(const SeriesHev& h, double P_g, const CycleStage& w,
                        const Stage& s) noexcept {
  const SeriesHev::Traction t = h.traction(w);
  Prepared p;
  p.feasible = t.feasible & h.genset.feasible(P_g);
  p.battery_power_W = t.motor_power_W + h.auxiliary_power_W - (P_g > 0 ? P_g : 0.0);
  p.fuel_kg = p.feasible ? h.genset.fuel_kg_s(P_g) * s.dt_s : 0.0;
  p.regen_W = t.motor_power_W < 0 ? -t.motor_power_W : 0.0;
  return p;
}

inline std::array<double, 12> signals(const SeriesHev& h, double soc, double P_g,
                                      const CycleStage& w, const BatteryElectric& pack) {
  SeriesHev::Traction t = h.traction(w);
  double Pb = t.motor_power_W + h.auxiliary_power_W - (P_g > 0 ? P_g : 0.0);
  BatteryPoint b;
  b.open_circuit_V = pack.open_circuit_V(soc);
  b.resistance_ohm = Pb > 0 ? pack.r_discharge_ohm(soc) : pack.r_charge_ohm(soc);
  b = ParallelHev::finish(b, Pb, pack.charge_efficiency, pack.max_discharge_A, pack.max_charge_A);
  Prepared p;
  p.battery_power_W = Pb;
  p.regen_W = t.motor_power_W < 0 ? -t.motor_power_W : 0.0;
  const BatteryPointData d =
      battery_point_data(b.open_circuit_V, pack.r_discharge_ohm(soc), pack.r_charge_ohm(soc), 0.0);
  const ChargeLimit c = charge_limit(d, p, pack);
  if (c.blended) {
    // the brake takes the recuperation the pack cannot: the motor's electric power rises by
    // the difference, its torque scaled with it (at the map's efficiency of the full torque)
    const double motor_W = t.motor_power_W + (c.battery_power_W - Pb);
    const double T = t.motor_torque_Nm * (t.motor_power_W < 0 ? motor_W / t.motor_power_W : 0.0);
    t.brake_torque_Nm += T - t.motor_torque_Nm;  // the brake takes the rest, >= 0
    t.motor_torque_Nm = T;
    t.motor_power_W = motor_W;
    Pb = c.battery_power_W;
    b = ParallelHev::finish(b, Pb, pack.charge_efficiency, pack.max_discharge_A,
                            pack.max_charge_A * (1 + 1e-9));
  }
  return {t.wheel_torque_Nm,
          t.motor_speed_rad_s,
          t.motor_torque_Nm,
          t.brake_torque_Nm,
          t.motor_power_W,
          P_g > 0 ? P_g : 0.0,
          Pb,
          b.current_A,
          b.soc_current_A,
          b.heat_W,
          h.genset.fuel_kg_s(P_g),
          b.open_circuit_V};
}
}  // namespace detail

/// Series hybrid, state SOC; control: generator electric power P_g (W); stage cost: fuel (kg).
struct SeriesSocModel {
  static constexpr std::size_t state_dim = 1;    ///< SOC
  static constexpr std::size_t control_dim = 1;  ///< P_g
  using Exogenous = CycleStage;                  ///< speed and acceleration (gear unused)
  using Prepared = detail::Prepared;             ///< traction + genset of one (stage, control)
  using PointData = detail::BatteryPointData;    ///< V_oc, R, 1/(2R) at a grid point
  static constexpr auto signal_names = series_signal_names;  ///< recorded signals

  SeriesHev hev;  ///< the vehicle

  /// Traction chain and genset of control u at stage w.
  Prepared prepare(const Control<1>& u, const CycleStage& w, const Stage& s) const noexcept {
    return detail::prepare(hev, u[0], w, s);
  }
  /// Battery data at a grid point (stage-free: computed once per point for the whole solve).
  PointData point_data(const State<1>& x) const noexcept {
    return detail::battery_point_data(hev.battery.open_circuit_V(x[0]),
                                      hev.battery.r_discharge_ohm(x[0]),
                                      hev.battery.r_charge_ohm(x[0]), 0.0);
  }
  /// The battery step for a prepared control at a point.
  StepResult<1> step_point(const State<1>& x, const PointData& d, const Prepared& p,
                           const Stage& s) const noexcept {
    const BatteryElectric& e = hev.battery;
    const detail::BatteryFlow b = detail::series_flow(d, p, e);
    StepResult<1> r;
    r.feasible = p.feasible & b.feasible;
    r.next[0] = x[0] - b.soc_current_A * (s.dt_s / e.capacity_As);
    r.cost = p.fuel_kg;
    return r;
  }
  /// `step_point` with the point data computed here.
  StepResult<1> step_prepared(const State<1>& x, const Prepared& p, const Stage& s) const noexcept {
    return step_point(x, point_data(x), p, s);
  }
  /// The whole step: `prepare`, then `step_prepared`.
  StepResult<1> step(const State<1>& x, const Control<1>& u, const CycleStage& w,
                     const Stage& s) const noexcept {
    return step_prepared(x, prepare(u, w, s), s);
  }
  /// Signals along a trajectory (`series_signal_names`).
  std::array<double, 12> signals(const State<1>& x, const Control<1>& u, const CycleStage& w,
                                 const Stage&) const {
    return detail::signals(hev, x[0], u[0], w, hev.battery);
  }
};

/// Series hybrid, states (SOC, battery temperature in deg C) with the two-channel thermal model
/// of the reference (`BatteryThermal`); control and cost as `SeriesSocModel`.
struct SeriesSocTempModel {
  static constexpr std::size_t state_dim = 2;    ///< SOC, theta (deg C)
  static constexpr std::size_t control_dim = 1;  ///< P_g
  using Exogenous = CycleStage;                  ///< speed and acceleration (gear unused)
  using Prepared = detail::Prepared;             ///< traction + genset of one (stage, control)
  using PointData = detail::BatteryPointData;    ///< V_oc, R, 1/(2R), cooling at a point
  static constexpr auto signal_names = series_signal_names;  ///< recorded signals

  SeriesHev hev;  ///< the vehicle

  /// Traction chain and genset of control u at stage w.
  Prepared prepare(const Control<1>& u, const CycleStage& w, const Stage& s) const noexcept {
    return detail::prepare(hev, u[0], w, s);
  }
  /// Battery data and cooling at a grid point (stage-free).
  PointData point_data(const State<2>& x) const noexcept {
    return detail::battery_point_data(
        hev.battery.open_circuit_V(x[0]), hev.battery.r_discharge_ohm(x[0]),
        hev.battery.r_charge_ohm(x[0]), hev.thermal.heat_removed_W(x[1]));
  }
  /// The battery and thermal step for a prepared control at a point.
  StepResult<2> step_point(const State<2>& x, const PointData& d, const Prepared& p,
                           const Stage& s) const noexcept {
    const BatteryElectric& e = hev.battery;
    const detail::BatteryFlow b = detail::series_flow(d, p, e);
    StepResult<2> r;
    r.feasible = p.feasible & b.feasible;
    r.next[0] = x[0] - b.soc_current_A * (s.dt_s / e.capacity_As);
    r.next[1] =
        x[1] + (b.heat_W - b.heat_removed_W) * (s.dt_s / hev.thermal.heat_capacity_J_per_K());
    r.cost = p.fuel_kg;
    return r;
  }
  /// `step_point` with the point data computed here.
  StepResult<2> step_prepared(const State<2>& x, const Prepared& p, const Stage& s) const noexcept {
    return step_point(x, point_data(x), p, s);
  }
  /// The whole step: `prepare`, then `step_prepared`.
  StepResult<2> step(const State<2>& x, const Control<1>& u, const CycleStage& w,
                     const Stage& s) const noexcept {
    return step_prepared(x, prepare(u, w, s), s);
  }
  /// Signals along a trajectory (`series_signal_names`).
  std::array<double, 12> signals(const State<2>& x, const Control<1>& u, const CycleStage& w,
                                 const Stage&) const {
    return detail::signals(hev, x[0], u[0], w, hev.battery);
  }
};

}  // namespace dpems::hev
