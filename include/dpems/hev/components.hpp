#pragma once
/// \file hev/components.hpp
/// Powertrain components of a parallel hybrid as small value types (SI units in the names).
/// Equations and default values: docs/hev.md, after the reference parallel HEV (the Mercedes
/// A-class based hybrid of Guzzella & Sciarretta, "Vehicle Propulsion Systems").

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <string>
#include <string_view>
#include <vector>

#include "dpems/error.hpp"
#include "dpems/hev/csv.hpp"
#include "dpems/hev/table.hpp"

namespace dpems::hev {

/// Longitudinal dynamics, eq. (1) of the paper without grade and rotating-mass factor.
///
/// Rolling resistance is a coefficient, F_roll = c_r (m g), so that a change of mass changes it
/// too. The default c_r = 144 / (1800 kg x 9.81 m/s^2) (rounded to the nearest double) gives
/// exactly the reference's 144 N for the reference mass: c_r x (1800 x 9.81) == 144.0 in double
/// arithmetic (tests/test_hev_docs.cpp checks it).
struct Vehicle {
  double mass_kg = 1800.0;                               ///< vehicle mass m (kg)
  double wheel_radius_m = 0.3;                           ///< dynamic wheel radius r_w (m)
  double rolling_coefficient = 144.0 / (1800.0 * 9.81);  ///< c_r (-)
  double gravity_mps2 = 9.81;                            ///< g (m/s^2)
  double aero_coeff_Ns2pm2 = 0.48;                       ///< 1/2 rho c_d A (N s^2 / m^2)

  /// Rolling resistance force c_r (m g) in N (144 N for the reference vehicle).
  double rolling_force_N() const noexcept { return rolling_coefficient * (mass_kg * gravity_mps2); }
  /// Traction force needed to follow speed v with acceleration a:
  /// F = c_r (m g) + (1/2 rho c_d A) v^2 + m a.
  double traction_force_N(double v_mps, double a_mps2) const noexcept {
    return rolling_force_N() + aero_coeff_Ns2pm2 * v_mps * v_mps + mass_kg * a_mps2;
  }
  /// Wheel torque T_w = F r_w for speed v and acceleration a.
  double wheel_torque_Nm(double v_mps, double a_mps2) const noexcept {
    return traction_force_N(v_mps, a_mps2) * wheel_radius_m;
  }
  /// Wheel speed v / r_w.
  double wheel_speed_rad_s(double v_mps) const noexcept { return v_mps / wheel_radius_m; }
  /// Wheel acceleration a / r_w.
  double wheel_accel_rad_s2(double a_mps2) const noexcept { return a_mps2 / wheel_radius_m; }
};

/// Gearbox + final drive as total wheel-to-crankshaft ratios; gear 0 = clutch open.
struct Transmission {
  /// Total wheel-to-crankshaft ratio of gears 1, 2, ...
  std::vector<double> ratios{17.0, 9.6, 6.3, 4.6, 3.7, 3.5};
  /// Transmission efficiency (input side driving, output side braking).
  double efficiency = 0.95;

  /// Number of gears.
  int gears() const noexcept { return static_cast<int>(ratios.size()); }
  /// Ratio of a gear (0 for gear 0 or any gear outside 1..gears()).
  double ratio(int gear) const noexcept {
    return (gear >= 1 && gear <= gears()) ? ratios[static_cast<std::size_t>(gear - 1)] : 0.0;
  }
  /// Crankshaft torque for a wheel torque: losses on the input side when driving, on the
  /// output side when braking.
  double crank_torque_Nm(double wheel_torque_Nm, int gear) const noexcept {
    const double r = ratio(gear);
    if (r == 0.0) return 0.0;
    return wheel_torque_Nm > 0 ? wheel_torque_Nm / r / efficiency
                               : wheel_torque_Nm / r * efficiency;
  }
};

/// A torque limit that is > 0 somewhere (all zeros: the machine could never deliver torque).
inline void require_some_torque(const Table1D& t, const std::string& name) {
  for (double v : t.values())
    if (v > 0) return;
  dpems::detail::fail_input(name, "a torque limit > 0 N m at some speed", "0 N m at every speed",
                            "give the machine's largest torque per speed");
}

/// The highest speed an engine map may list, in rad/s (19,099 rpm; racing engines stay below
/// it). A map in rpm lists about ten times the speed in rad/s, and would be read as an engine
/// that runs that fast.
inline constexpr double max_engine_map_rad_s = 2000.0;
/// The highest speed an electric machine's map or torque limit may list, in rad/s (38,197 rpm).
inline constexpr double max_motor_map_rad_s = 4000.0;

/// Refuses speeds above `limit` rad/s: `speeds` are row `i`'s values of the table `t`
/// (column `column`) of a `machine` map. A map in rpm is the usual cause.
inline void check_map_speeds(const CsvTable& t, const std::vector<double>& speeds,
                             const std::string& column, double limit, const std::string& machine) {
  using dpems::detail::num;
  for (std::size_t i = 0; i < speeds.size(); ++i)
    if (speeds[i] > limit) {
      const double top = *std::max_element(speeds.begin(), speeds.end());
      dpems::detail::fail_input(t.where(i) + " column " + column,
                                "speeds in rad/s of at most " + num(limit) + " (" +
                                    num(limit * 30.0 / std::numbers::pi, 5) + " rpm) in " + machine,
                                num(speeds[i], 6) + " (the highest: " + num(top, 6) + ")",
                                "the speeds are in rad/s, not rpm: " + num(top, 4) + " rpm is " +
                                    num(top * std::numbers::pi / 30.0, 4) +
                                    " rad/s (multiply rpm by pi/30)");
    }
}

namespace detail {
/// A map table has the columns it is read by and no others: an unknown one would be ignored
/// (a trial's engine map with a bsfc_g_kWh column ran without a word; cycle files refuse them).
inline void only_columns(const CsvTable& t, std::initializer_list<std::string_view> known) {
  for (const auto& h : t.header) {
    bool ok = false;
    for (const auto k : known) ok = ok || h == k;
    if (ok) continue;
    std::string names;
    for (const auto k : known) {
      if (!names.empty()) names.append(", ");
      names.append(k);
    }
    dpems::detail::fail_input(t.source, "only the columns " + names,
                              "the column '" + shown(h) + "', which the reader would ignore",
                              "remove the column (unknown columns are refused, so that a "
                              "misnamed one is not silently ignored)");
  }
}
}  // namespace detail

/// Willans-type engine: internal efficiency, drag torque and full-load torque over speed.
struct Engine {
  Table1D drag_Nm;        ///< T_drag(w), clamped to the table's speed range
  Table1D efficiency;     ///< eta_e(w), linear with extrapolation
  Table1D max_torque_Nm;  ///< T_max(w), linear with extrapolation
  /// Rotating inertia (kg m^2).
  double inertia_kgm2 = 0.14;
  /// No engine torque below this speed (rad/s).
  double idle_speed_rad_s = 100.0;
  /// Fuel lower heating value H (J/kg).
  double lower_heating_value_J_per_kg = 42.5e6;

  /// Drag torque including the inertia torque at crank acceleration dw.
  double drag_torque_Nm(double w_rad_s, double dw_rad_s2) const noexcept {
    return inertia_kgm2 * dw_rad_s2 + drag_Nm.clamped(w_rad_s);
  }
  /// Fuel mass flow for output torque T at speed w (0 when T <= 0 or w <= 0).
  double fuel_rate_kg_s(double T_Nm, double w_rad_s) const noexcept {
    if (!(T_Nm > 0) || !(w_rad_s > 0)) return 0.0;
    return T_Nm * w_rad_s / (efficiency(w_rad_s) * lower_heating_value_J_per_kg);
  }
  /// The highest speed of the map, taken as the engine's maximum speed (rad/s).
  double max_speed_rad_s() const noexcept { return efficiency.x_max(); }
  /// True when the engine can deliver T at w: always when T <= 0 (it delivers nothing), else
  /// when idle <= w <= the map's highest speed and T <= T_max(w). (A T_max extrapolated below 0
  /// under the map's first speed does not forbid standstill or electric driving; above the
  /// map, efficiency and T_max would be extrapolated guesses, so the engine gives no torque.)
  bool feasible(double T_Nm, double w_rad_s) const noexcept {
    if (T_Nm <= 0) return true;
    if (w_rad_s < idle_speed_rad_s || w_rad_s > max_speed_rad_s()) return false;
    return T_Nm <= max_torque_Nm(w_rad_s);
  }

  /// Refuses a map whose largest drag torque reaches its largest full-load torque: an engine
  /// drags far less than it delivers (the reference: 30 against 163 N m), and such a map has
  /// the two columns swapped.
  static void check_drag_below_full_load(const CsvTable& t) {
    using dpems::detail::num;
    const auto drag = t.values("T_drag_Nm"), full = t.values("T_max_Nm");
    std::size_t id = 0, im = 0;
    for (std::size_t i = 0; i < drag.size(); ++i) {
      if (drag[i] > drag[id]) id = i;
      if (full[i] > full[im]) im = i;
    }
    if (full.empty() || full[im] > drag[id]) {
      // and row by row: a full-load torque (inside the engine, drag included: docs/hev.md)
      // below the drag leaves no torque at the wheels there (a trial's T_max_Nm in kW: 12 N m
      // at 80 rad/s against 18 of drag; target_unreachable, blamed on the grid). 0 marks a
      // speed where the engine gives nothing.
      for (std::size_t i = 0; i < drag.size(); ++i)
        if (full[i] > 0 && full[i] <= drag[i])
          dpems::detail::fail_input(
              t.where(i) + " column T_max_Nm",
              "a full-load torque above the drag torque (" + num(drag[i], 6) +
                  " N m in this row): T_max_Nm is the torque inside the engine at full load, "
                  "the drag included (docs/hev.md), or 0 where it gives none",
              num(full[i], 6) + " N m",
              "the torque is in N m, not kW; from a brake full-load curve, add the drag: "
              "T_max_Nm = brake torque + T_drag_Nm");
      return;
    }
    dpems::detail::fail_input(
        t.where(id) + " column T_drag_Nm",
        "drag torques below the full-load torques (the largest T_max_Nm is " + num(full[im], 6) +
            " N m, at " + t.where(im) + ")",
        num(drag[id], 6) + " N m",
        "check the column order: w_rad_s, T_drag_Nm, eta_internal, T_max_Nm (the drag is the "
        "small torque that turns the unfired engine)");
  }

  /// Reads `w_rad_s,T_drag_Nm,eta_internal,T_max_Nm`.
  static Engine from_csv(const std::string& path) { return from_table(read_csv(path)); }
  /// The same from a parsed table (its `source` names it in messages).
  static Engine from_table(const CsvTable& t) {
    const std::string& path = t.source;
    detail::only_columns(t, {"w_rad_s", "T_drag_Nm", "eta_internal", "T_max_Nm"});
    const auto w = t.values("w_rad_s");
    (void)detail::named_axis(w, path + " w_rad_s");  // the axis column named in its errors
    check_map_speeds(t, w, "w_rad_s", max_engine_map_rad_s, "an engine map");
    t.require(
        "eta_internal", [](double v) { return v > 0 && v <= 1; }, "efficiencies in (0, 1]",
        "efficiency is a ratio, not a percentage");
    t.require(
        "T_drag_Nm", [](double v) { return v >= 0; },
        "drag torques >= 0 N m (the torque it takes to turn the unfired engine)",
        "give the drag as a positive torque");
    t.require(
        "T_max_Nm", [](double v) { return v >= 0; }, "full-load torques >= 0 N m",
        "give the largest torque the engine delivers, a positive number");
    // (a trial's row of 1e300 N m was accepted: an engine without a torque limit, -1.9 % fuel)
    t.require(
        "T_max_Nm", [](double v) { return v <= 1e4; },
        "full-load torques of at most 10000 N m (beyond any vehicle's engine)",
        "the torque is in N m: check that row for a typo");
    Engine e;
    e.drag_Nm = Table1D(w, t.values("T_drag_Nm"), path + " T_drag_Nm");
    e.efficiency = Table1D(w, t.values("eta_internal"), path + " eta_internal");
    e.max_torque_Nm = Table1D(w, t.values("T_max_Nm"), path + " T_max_Nm");
    require_some_torque(e.max_torque_Nm, path + " T_max_Nm");
    check_drag_below_full_load(t);
    return e;
  }
};

/// Electric machine: efficiency map over (speed, |torque|) and a torque limit over speed.
struct Motor {
  Table2D efficiency;     ///< eta_m(w, |T|); outside the map the point is infeasible
  Table1D max_torque_Nm;  ///< T_max(w), symmetric for generating, linear with extrapolation
  /// Rotating inertia (kg m^2).
  double inertia_kgm2 = 0.03;

  /// True when (w, T) is inside the map and within the torque limit.
  bool feasible(double T_Nm, double w_rad_s) const noexcept {
    const double a = std::abs(T_Nm);
    if (!efficiency.contains(w_rad_s, a)) return false;
    return a <= max_torque_Nm(w_rad_s);
  }
  /// Electric power at the terminals: w T / eta when motoring, w T eta when generating;
  /// eta = 1 at standstill. Only meaningful for feasible points.
  double electric_power_W(double T_Nm, double w_rad_s) const noexcept {
    if (w_rad_s == 0.0 || T_Nm == 0.0) return 0.0;
    const double eta = efficiency(w_rad_s, std::abs(T_Nm));
    return T_Nm >= 0 ? w_rad_s * T_Nm / eta : w_rad_s * T_Nm * eta;
  }

  /// Reads the efficiency map (first column speeds, header row torques) and the torque limit.
  static Motor from_csv(const std::string& map_path, const std::string& limit_path) {
    return from_tables(read_csv(map_path), read_csv(limit_path));
  }
  /// The same from parsed tables.
  static Motor from_tables(const CsvTable& m, const CsvTable& l) {
    const std::string& map_path = m.source;
    detail::only_columns(l, {"w_rad_s", "T_max_Nm"});
    if (m.header.size() < 3)
      dpems::detail::fail_input(map_path, "a speed column and at least 2 torque columns",
                                std::to_string(m.header.size()) + " columns",
                                "the header lists the map's torques in N m");
    std::vector<double> torques;
    for (std::size_t i = 1; i < m.header.size(); ++i) {
      char* end = nullptr;
      const double v = std::strtod(m.header[i].c_str(), &end);
      if (end == m.header[i].c_str() || *end != '\0')
        dpems::detail::fail_input(map_path + ":1", "torque values in the header row",
                                  "'" + m.header[i] + "'",
                                  "the header lists the map's torques in N m");
      torques.push_back(v);
    }
    std::vector<double> speeds, eta;
    for (std::size_t j = 0; j < m.rows.size(); ++j) {
      const auto& r = m.rows[j];
      speeds.push_back(r[0]);
      for (std::size_t i = 1; i < r.size(); ++i) {
        if (!(r[i] > 0 && r[i] <= 1))
          dpems::detail::fail_input(
              m.where(j) + " at torque " + m.header[i] + " N m", "efficiencies in (0, 1]",
              dpems::detail::num(r[i]),
              r[i] == 0    ? "an efficiency of 0 (undefined at zero torque or speed, where the map "
                             "is read only at its edge): give the value of the neighbouring point"
              : r[i] > 100 ? "efficiency is a ratio, not a percentage; a loss map in W needs "
                             "converting: eta = P_out / (P_out + losses)"
                           : "efficiency is a ratio, not a percentage");
        eta.push_back(r[i]);
      }
    }
    l.require(
        "T_max_Nm", [](double v) { return v >= 0; }, "torque limits >= 0 N m",
        "give the largest torque magnitude, a positive number (it is symmetric for generating)");
    check_map_speeds(m, speeds, m.header[0], max_motor_map_rad_s,
                     "an electric machine's efficiency map");
    const auto lw = l.values("w_rad_s");
    {
      // speeds that do not rise beside torques that do: the two columns' values are swapped
      const auto lt = l.values("T_max_Nm");
      bool w_up = true, t_up = lt.size() > 1;
      for (std::size_t i = 1; i < lw.size(); ++i) {
        w_up = w_up && lw[i] > lw[i - 1];
        t_up = t_up && lt[i] > lt[i - 1];
      }
      if (!w_up && t_up)
        dpems::detail::fail_input(l.source + " w_rad_s", "speeds that rise from row to row",
                                  "speeds that do not, beside torques that do",
                                  "the values of the two columns look swapped: w_rad_s first, "
                                  "T_max_Nm second, as the header says");
    }
    check_map_speeds(l, lw, "w_rad_s", max_motor_map_rad_s, "an electric machine's torque limit");
    Motor mo;
    mo.efficiency = Table2D(speeds, torques, eta, map_path);
    mo.max_torque_Nm = Table1D(lw, l.values("T_max_Nm"), l.source);
    require_some_torque(mo.max_torque_Nm, l.source + " T_max_Nm");
    check_same_speed_range(mo, map_path, l.source);
    // a limit far above the map's torques (the map makes them infeasible anyway) is a power
    const double tmap = mo.efficiency.y_axis().hi();
    for (std::size_t i = 0; i < l.rows.size(); ++i) {
      const double v = mo.max_torque_Nm.values()[i];
      if (v > 4 * tmap)
        dpems::detail::fail_input(
            l.where(i) + " column T_max_Nm",
            "torque limits within about the efficiency map's torques (up to " +
                dpems::detail::num(tmap) + " N m, in " + map_path + ")",
            dpems::detail::num(v, 6) + " N m",
            "the limit is a torque in N m, not a power in W (torque = power / speed)");
    }
    return mo;
  }

  /// Refuses a transposed efficiency map, and a map and a torque limit whose highest speeds
  /// differ by more than 4x: one of the two is in other units (rpm against rad/s gives 9.55x).
  static void check_same_speed_range(const Motor& m, const std::string& map,
                                     const std::string& limit) {
    const double wm = m.efficiency.x_axis().hi(), wl = m.max_torque_Nm.x_max();
    const double tm = m.efficiency.y_axis().hi();
    double tl = 0;
    for (const double v : m.max_torque_Nm.values()) tl = std::max(tl, v);
    // how far apart two highest values are, as a factor (>= 1; infinite where one is not > 0)
    const auto apart = [](double a, double b) {
      return a > 0 && b > 0 ? std::max(a / b, b / a) : std::numeric_limits<double>::infinity();
    };
    // a transposed map: its speeds are about the limit's torques and its torques about the
    // limit's speeds, while read the right way round they are not (a trial's map with speeds
    // 4x short of the limit's and torques 4.4x beyond it was accepted: +34 % fuel)
    const bool transposed =
        std::max(apart(wm, tl), apart(tm, wl)) <= 1.5 && std::max(apart(wm, wl), apart(tm, tl)) > 2;
    if (!transposed && apart(wm, wl) <= 4) return;
    if (transposed)
      dpems::detail::fail_input(
          map, "an efficiency map with speeds down the first column and torques in the header row",
          "one whose speeds (up to " + dpems::detail::num(wm) +
              ") look like the torque limit's torques (up to " + dpems::detail::num(tl) +
              " N m in " + limit + ") and whose torques (up to " + dpems::detail::num(tm) +
              ") like its speeds (up to " + dpems::detail::num(wl) + " rad/s)",
          "the map looks transposed: write one row per speed (w_rad_s first), one column per "
          "torque");
    dpems::detail::fail_input(
        limit + " w_rad_s",
        "a torque limit over about the speeds of the efficiency map " + map + " (up to " +
            dpems::detail::num(wm) + " rad/s)",
        "speeds up to " + dpems::detail::num(wl) + " rad/s, " +
            dpems::detail::num(wl > wm ? wl / wm : wm / wl, 3) + " times " +
            (wl > wm ? "higher" : "lower"),
        "one of the two tables is in other units: give both in rad/s (rpm times pi/30)");
  }
};

/// Battery equivalent circuit (eqs. 2-5): open-circuit voltage and resistances over SOC,
/// coulombic efficiency and current limits.
struct BatteryElectric {
  Table1D open_circuit_V;   ///< V_oc(SOC), linear with extrapolation
  Table1D r_discharge_ohm;  ///< R_dis(SOC)
  Table1D r_charge_ohm;     ///< R_chg(SOC)
  /// Capacity (A s).
  double capacity_As = 6.0 * 3600.0;
  double charge_efficiency = 0.9;  ///< coulombic efficiency when charging (1 when discharging)
  /// Largest SOC current when discharging (A).
  double max_discharge_A = 100.0;
  /// Largest SOC current magnitude when charging (A).
  double max_charge_A = 125.0;

  /// Reads `soc,voc_V,r_dis_ohm,r_chg_ohm`.
  static BatteryElectric from_csv(const std::string& path) { return from_table(read_csv(path)); }
  /// The same from a parsed table.
  static BatteryElectric from_table(const CsvTable& t) {
    const std::string& path = t.source;
    detail::only_columns(t, {"soc", "voc_V", "r_dis_ohm", "r_chg_ohm"});
    const auto soc = t.values("soc");
    (void)detail::named_axis(soc, path + " soc");  // the axis column named in its errors
    BatteryElectric b;
    b.open_circuit_V = Table1D(soc, t.values("voc_V"), path + " voc_V");
    b.r_discharge_ohm = Table1D(soc, t.values("r_dis_ohm"), path + " r_dis_ohm");
    b.r_charge_ohm = Table1D(soc, t.values("r_chg_ohm"), path + " r_chg_ohm");
    require_battery_values(t);
    require_voltage_rises(path, soc, t.values("voc_V"), t.values("r_dis_ohm"), "");
    return b;
  }
  /// V_oc at the table's highest SOC not below that at its lowest: a column that falls is
  /// depth of discharge (a trial's table with DoD as its soc column ran optimal, or stopped in
  /// the boundary line's search with an error about controls). Not where a resistance is as
  /// large as its voltage: the columns are swapped then (the vehicle file's pack-power check
  /// says so).
  static void require_voltage_rises(const std::string& path, const std::vector<double>& soc,
                                    const std::vector<double>& voc, const std::vector<double>& r,
                                    const std::string& at) {
    if (soc.size() < 2 || !(voc.back() < voc.front())) return;
    for (std::size_t i = 0; i < voc.size() && i < r.size(); ++i)
      if (!(r[i] < voc[i])) return;
    dpems::detail::fail_input(
        path + " voc_V" + at,
        "open-circuit voltages that rise with SOC (a charged battery has the higher voltage)",
        dpems::detail::num(voc.front()) + " V at SOC " + dpems::detail::num(soc.front()) + " and " +
            dpems::detail::num(voc.back()) + " V at SOC " + dpems::detail::num(soc.back()),
        "a voltage that falls so belongs to a depth of discharge column (DoD = 1 - SOC): "
        "write 1 - DoD in the soc column and sort the rows by it");
  }
  /// V_oc and the resistances of a battery table > 0, with the file and line of the first that
  /// is not (for a table per cell: before it is scaled to the pack).
  static void require_battery_values(const CsvTable& t) {
    const auto positive = [](double v) { return v > 0; };
    t.require("voc_V", positive, "open-circuit voltages > 0 V", "voltages are in V");
    for (const char* c : {"r_dis_ohm", "r_chg_ohm"})
      t.require(c, positive, "positive resistances", "resistances are in ohm and must be > 0");
  }
};

/// Lumped battery thermal model with two air channels (eqs. 6-18, entropic term neglected).
struct BatteryThermal {
  /// Thermal mass m_b (kg).
  double mass_kg = 3.84;
  /// Specific heat c_b (J/(kg K)).
  double specific_heat_J_per_kgK = 800.0;
  double heat_transfer_W_per_m2K = 25.0;              ///< h, both channels (assumed)
  double channel_area_m2 = 0.19 * 0.145;              ///< A_ch per channel (assumed)
  std::array<double, 2> air_flow_m3_s{0.002, 0.002};  ///< q_i (assumed)
  /// Cooling air density (kg/m^3).
  double air_density_kg_m3 = 1.16;
  /// Cooling air specific heat (J/(kg K)).
  double air_specific_heat_J_per_kgK = 1007.0;
  std::array<double, 2> inlet_temp_C{20.0, 20.0};  ///< theta_in,i (assumed)

  /// M_b c_b (J/K).
  double heat_capacity_J_per_K() const noexcept { return mass_kg * specific_heat_J_per_kgK; }
  /// 1 / (R_ku,i + R_u,i) of channel i, in W/K.
  double channel_conductance_W_per_K(std::size_t i) const noexcept {
    const double r_ku = 1.0 / (heat_transfer_W_per_m2K * channel_area_m2);
    const double r_u = 1.0 / (air_density_kg_m3 * air_specific_heat_J_per_kgK * air_flow_m3_s[i]);
    return 1.0 / (r_ku + r_u);
  }
  /// Alpha1 = G_1 + G_2 (W/K).
  double alpha1_W_per_K() const noexcept {
    return channel_conductance_W_per_K(0) + channel_conductance_W_per_K(1);
  }
  /// Alpha2 = -G_1 (W/K).
  double alpha2_W_per_K() const noexcept { return -channel_conductance_W_per_K(0); }
  /// Alpha3 = -G_2 (W/K).
  double alpha3_W_per_K() const noexcept { return -channel_conductance_W_per_K(1); }
  /// Heat removed by the air at pack temperature theta (eq. 12).
  double heat_removed_W(double theta_C) const noexcept {
    return alpha1_W_per_K() * theta_C + alpha2_W_per_K() * inlet_temp_C[0] +
           alpha3_W_per_K() * inlet_temp_C[1];
  }
  /// Explicit Euler step of eq. (18) over dt with heat generation Q_g.
  double next_temp_C(double theta_C, double heat_generated_W, double dt_s) const noexcept {
    return theta_C + dt_s * (heat_generated_W - heat_removed_W(theta_C)) / heat_capacity_J_per_K();
  }
};

/// Temperature-dependent pack electrics (beyond the paper): V_oc and R over (SOC, theta) from
/// cell data, n cells in series.
struct BatteryElectricByTemp {
  Table2D open_circuit_V;   ///< pack V_oc(theta, SOC)
  Table2D r_discharge_ohm;  ///< pack R_dis(theta, SOC)
  Table2D r_charge_ohm;     ///< pack R_chg(theta, SOC)
  /// Capacity (A s).
  double capacity_As = 15.0 * 3600.0;
  /// Coulombic efficiency when charging.
  double charge_efficiency = 0.9;
  /// Largest SOC current when discharging (A).
  double max_discharge_A = 100.0;
  /// Largest SOC current magnitude when charging (A).
  double max_charge_A = 125.0;
  /// Cells in series (V and R scale with it).
  int cells_in_series = 70;

  /// Reads `temp_C,soc,voc_V,...,r_dis_15Ah_ohm,r_chg_15Ah_ohm` (rows grouped by temperature,
  /// same SOC list in each group) and scales cell values to `cells` in series. Outside the
  /// table's temperatures the values are clamped (no extrapolation of cell chemistry).
  static BatteryElectricByTemp from_csv(const std::string& path, int cells = 70) {
    return from_table(read_csv(path), cells);
  }
  /// The same from a parsed table; `r_dis_column` and `r_chg_column` name the resistance
  /// columns to use (the file also holds the unscaled 6 Ah cell's `r_dis_ohm`, `r_chg_ohm`).
  static BatteryElectricByTemp from_table(const CsvTable& t, int cells = 70,
                                          const std::string& r_dis_column = "r_dis_15Ah_ohm",
                                          const std::string& r_chg_column = "r_chg_15Ah_ohm") {
    const std::string& path = t.source;
    if (cells < 1)
      dpems::detail::fail_input(path, "at least 1 cell in series", std::to_string(cells), "");
    const auto temp = t.values("temp_C"), soc = t.values("soc"), voc = t.values("voc_V"),
               rd = t.values(r_dis_column), rc = t.values(r_chg_column);
    std::vector<double> temps, socs;
    for (std::size_t i = 0; i < temp.size(); ++i) {
      if (temps.empty() || temp[i] != temps.back()) temps.push_back(temp[i]);
      if (temps.size() == 1) socs.push_back(soc[i]);
    }
    if (temps.size() * socs.size() != temp.size())
      dpems::detail::fail_input(path, "rows grouped by temperature with the same SOC list in each",
                                std::to_string(temp.size()) + " rows for " +
                                    std::to_string(temps.size()) + " temperatures",
                                "sort by temp_C, then soc");
    for (std::size_t i = 0; i < temp.size(); ++i)
      if (soc[i] != socs[i % socs.size()])
        dpems::detail::fail_input(path + ":" + std::to_string(t.line[i]),
                                  "soc " + dpems::detail::num(socs[i % socs.size()]),
                                  dpems::detail::num(soc[i]),
                                  "every temperature group needs the same SOC breakpoints");
    // the cell chemistry must be physical: a resistance <= 0 would make heat negative and an
    // "optimal" result meaningless, a voltage <= 0 would reverse the power flow
    for (std::size_t i = 0; i < temp.size(); ++i) {
      const std::string where = path + ":" + std::to_string(t.line[i]);
      if (!(voc[i] > 0))
        dpems::detail::fail_input(where, "a positive open-circuit voltage voc_V",
                                  dpems::detail::num(voc[i]),
                                  "cell voltages are in V and must be > 0");
      if (!(rd[i] > 0) || !(rc[i] > 0)) {
        std::string expected = "positive resistances ";
        expected += r_dis_column;
        expected += " and ";
        expected += r_chg_column;
        std::string got = dpems::detail::num(rd[i]);
        got += " and ";
        got += dpems::detail::num(rc[i]);
        dpems::detail::fail_input(where, expected, got, "resistances are in ohm and must be > 0");
      }
    }
    for (std::size_t g = 0; g < temps.size(); ++g) {
      const auto at = [&](const std::vector<double>& x, std::size_t i) {
        return x.begin() + static_cast<std::ptrdiff_t>(i * socs.size());
      };
      BatteryElectric::require_voltage_rises(path, socs,
                                             std::vector<double>(at(voc, g), at(voc, g + 1)),
                                             std::vector<double>(at(rd, g), at(rd, g + 1)),
                                             " (temp_C " + dpems::detail::num(temps[g]) + ")");
    }
    const double n = cells;
    std::vector<double> v(voc), a(rd), c(rc);
    for (auto& x : v) x *= n;
    for (auto& x : a) x *= n;
    for (auto& x : c) x *= n;
    BatteryElectricByTemp b;
    b.cells_in_series = cells;
    b.open_circuit_V = Table2D(temps, socs, v, path + " voc_V");
    b.r_discharge_ohm = Table2D(temps, socs, a, path + " " + r_dis_column);
    b.r_charge_ohm = Table2D(temps, socs, c, path + " " + r_chg_column);
    return b;
  }
};

}  // namespace dpems::hev
