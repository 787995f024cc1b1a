#pragma once
/// \file examples/phev_study/studies.hpp
/// The paper's three studies on the reference parallel HEV (docs/paper-reproduction.md):
/// A — DP with state SOC; B — battery temperature simulated along A's optimum; C — DP with
/// states (SOC, theta). Used by the `phev_study` program, its tests and the benchmarks; not part
/// of the installed library (one paper's studies). Include it as <phev_study/studies.hpp> with
/// examples/ on the include path.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "dpems/hev/components.hpp"
#include "dpems/hev/cycle.hpp"
#include "dpems/hev/parallel_hev.hpp"
#include "dpems/hev/series_hev.hpp"
#include "dpems/solve.hpp"

namespace dpems::hev {

/// Settings of the studies; defaults reproduce the reference (docs/hev.md, section 2).
struct StudySettings {
  std::size_t soc_points = 61;      ///< SOC grid points over [soc_lo, soc_hi]
  std::size_t temp_points = 41;     ///< temperature grid points over [temp_lo_C, temp_hi_C]
  std::size_t control_points = 21;  ///< torque-split points over [-1, 1]
  double soc_lo = 0.4, soc_hi = 0.7;
  double temp_lo_C = 10.0, temp_hi_C = 30.0;
  double soc0 = 0.55;
  double temp0_C = 20.0;
  double soc_final_lo = 0.55, soc_final_hi = 0.56;
  double temp_final_lo_C = 15.0, temp_final_hi_C = 25.0;
  bool gear_control = false;             ///< DP picks the gear as a second, discrete control
  bool coupled_battery = false;          ///< study C with temperature-dependent pack electrics
  double fuel_density_kg_per_l = 0.745;  ///< assumed gasoline density for L/100 km
  Options options{};                     ///< engine options (final-state method, threads, ...)
  /// Use the most accurate final-state method of each study, ignoring options.final_state:
  /// the boundary line for study A (one state), the level set for study C (two states).
  bool accurate_final_state = true;
  std::string coupled_cell_csv;  ///< li_ion_cell_by_temperature.csv for coupled_battery
  int coupled_cells_in_series = 70;
  /// The temperature-dependent pack itself (from a vehicle file); when set, coupled_cell_csv
  /// and coupled_cells_in_series are not used.
  std::shared_ptr<const BatteryElectricByTemp> coupled_pack;
  /// Largest point count of one grid axis `validate` accepts.
  static constexpr std::size_t max_axis_points = 1'000'000;

  /// Throws InvalidInput for settings that cannot describe a study.
  void validate() const {
    auto need = [](bool ok, const std::string& what, const std::string& expected,
                   const std::string& got, const std::string& hint) {
      if (!ok) dpems::detail::fail_input(what, expected, got, hint);
    };
    // upper bounds keep an absurd count from ending in vector::max_size or bad_alloc when the
    // axis is built; the memory estimate (check_study_a/c) bounds the grid as a whole
    need(soc_points >= 2 && soc_points <= max_axis_points, "soc_points",
         "2 to " + std::to_string(max_axis_points), std::to_string(soc_points),
         "61 reproduces the reference");
    need(temp_points >= 2 && temp_points <= max_axis_points, "temp_points",
         "2 to " + std::to_string(max_axis_points), std::to_string(temp_points),
         "41 reproduces the reference");
    need(control_points >= 2 && control_points <= max_axis_points, "control_points",
         "2 to " + std::to_string(max_axis_points), std::to_string(control_points),
         "21 reproduces the reference");
    need(soc_lo < soc_hi && soc_lo >= 0 && soc_hi <= 1, "SOC grid", "0 <= lo < hi <= 1",
         "[" + dpems::detail::num(soc_lo) + ", " + dpems::detail::num(soc_hi) + "]", "");
    need(temp_lo_C < temp_hi_C, "temperature grid", "lo < hi",
         "[" + dpems::detail::num(temp_lo_C) + ", " + dpems::detail::num(temp_hi_C) + "]", "");
    need(soc0 >= soc_lo && soc0 <= soc_hi, "soc0",
         "a start inside the SOC grid [" + dpems::detail::num(soc_lo) + ", " +
             dpems::detail::num(soc_hi) + "]",
         dpems::detail::num(soc0),
         soc0 > 1 ? "the SOC is a fraction (0.55), not a percentage"
                  : "the start is --soc0 or a vehicle file's /initial/soc, the grid its /grids/soc "
                    "(min, max): move the one or widen the other");
    need(temp0_C >= temp_lo_C && temp0_C <= temp_hi_C, "temp0",
         "a start inside the temperature grid [" + dpems::detail::num(temp_lo_C) + ", " +
             dpems::detail::num(temp_hi_C) + "]",
         dpems::detail::num(temp0_C),
         "the start is --temp0 or a vehicle file's /initial/temperature_C, the grid its "
         "/grids/temperature_C (min, max): move the one or widen the other");
    need(soc_final_lo <= soc_final_hi, "soc_final", "lo <= hi",
         dpems::detail::num(soc_final_lo) + ", " + dpems::detail::num(soc_final_hi), "");
    need(temp_final_lo_C <= temp_final_hi_C, "temp_final", "lo <= hi",
         dpems::detail::num(temp_final_lo_C) + ", " + dpems::detail::num(temp_final_hi_C), "");
    // a target outside the grid: named here in the study's terms (the engine would say
    // "state 0" and not where the values came from)
    need(soc_final_hi >= soc_lo && soc_final_lo <= soc_hi, "soc_final",
         "a final SOC target that overlaps the SOC grid [" + dpems::detail::num(soc_lo) + ", " +
             dpems::detail::num(soc_hi) + "]",
         "[" + dpems::detail::num(soc_final_lo) + ", " + dpems::detail::num(soc_final_hi) + "]",
         soc_final_hi > 1 ? "the SOC is a fraction (0.55), not a percentage"
                          : "the target is --soc-final or a vehicle file's /targets/soc, the grid "
                            "its /grids/soc (min, max): move the one or widen the other");
    need(temp_final_hi_C >= temp_lo_C && temp_final_lo_C <= temp_hi_C, "temp_final",
         "a final temperature target that overlaps the temperature grid [" +
             dpems::detail::num(temp_lo_C) + ", " + dpems::detail::num(temp_hi_C) + "]",
         "[" + dpems::detail::num(temp_final_lo_C) + ", " + dpems::detail::num(temp_final_hi_C) +
             "]",
         "the target is --temp-final or a vehicle file's /targets/temperature_C, the grid its "
         "/grids/temperature_C (min, max): move the one or widen the other");
    need(fuel_density_kg_per_l > 0, "fuel_density", "a positive density",
         dpems::detail::num(fuel_density_kg_per_l), "gasoline is about 0.745 kg/L");
    options.validate();
  }
};

/// A named column of a trajectory (one value per stage 0..N; the last row holds the final state
/// and NaN for per-stage quantities).
struct Column {
  std::string name;
  std::vector<double> values;
};

/// Result of one study.
struct StudyResult {
  std::string study;  ///< "A", "B", "C" or "C-coupled"
  std::string description;
  Status status = Status::optimal;
  std::string message;
  /// Why --final-state auto left its first choice (the boundary line) for the level set, or "".
  std::string fallback;
  double fuel_kg = std::numeric_limits<double>::quiet_NaN();
  double fuel_l_per_100km = std::numeric_limits<double>::quiet_NaN();
  double fuel_density_kg_per_l = 0.745;
  double distance_m = 0;
  double final_soc = std::numeric_limits<double>::quiet_NaN();
  double peak_temp_C = std::numeric_limits<double>::quiet_NaN();
  double final_temp_C = std::numeric_limits<double>::quiet_NaN();
  double min_temp_C = std::numeric_limits<double>::quiet_NaN();
  std::size_t soc_points = 0, temp_points = 0, control_points = 0, stages = 0;
  std::size_t evaluations = 0;  ///< state points x controls x stages of the backward pass
  double wall_s = 0;
  Diagnostics diagnostics;
  std::vector<Column> columns;       ///< time_s, speed_mps, gear, u, soc, temp_C, signals...
  std::vector<Control<2>> controls;  ///< (u, gear) per stage, for study B

  const Column* column(const std::string& name) const {
    for (const auto& c : columns)
      if (c.name == name) return &c;
    return nullptr;
  }
};

namespace detail {
inline double nan() { return std::numeric_limits<double>::quiet_NaN(); }

/// Rethrows the InvalidInput or RuntimeFailure a solve threw with `where` ("phev_study: study
/// A: ") before it and the library's names in phev_study's words (cli_text); others as they
/// are. Call in a catch block.
[[noreturn]] inline void rethrow_in_cli_words(const std::string& where);

/// A library message in phev_study's words: the C++ names of the options phev_study has
/// become its command-line options (a trial's error said "use FinalStateMethod::level_set").
inline std::string cli_text(std::string m) {
  static const std::pair<const char*, const char*> names[] = {
      {"FinalStateMethod::level_set", "--final-state level-set"},
      {"FinalStateMethod::penalty", "--final-state penalty"},
      {"FinalStateMethod::boundary_line", "--final-state boundary-line"},
      {"ForwardMode::value", "--forward value"},
      {"ForwardMode::policy", "--forward policy"},
      {"ForwardMode::automatic", "--forward auto"},
      {"Options::infeasible_cost", "--infeasible-cost"},
      {"a large infeasible_cost", "a large --infeasible-cost"},
      {"Options::threads", "--threads"},
      {"Options::kernel", "--kernel"}};
  for (const auto& [cpp, cli] : names)
    for (std::size_t at = m.find(cpp); at != std::string::npos; at = m.find(cpp, at))
      m.replace(at, std::char_traits<char>::length(cpp), cli), at += std::strlen(cli);
  return m;
}

inline void rethrow_in_cli_words(const std::string& where) {
  try {
    throw;
  } catch (const Cancelled&) {
    throw;  // (a Ctrl-C: the callers say so)
  } catch (const InvalidInput& e) {
    throw InvalidInput(where + cli_text(e.what()));
  } catch (const RuntimeFailure& e) {
    throw RuntimeFailure(where + cli_text(e.what()));
  }
}

template <class Sol>
void fill(StudyResult& r, const Sol& s, const DriveCycle& cyc, bool has_temp, bool gear_ctrl) {
  constexpr std::size_t N = std::tuple_size_v<typename decltype(s.states)::value_type>;
  const std::size_t K = cyc.size();
  r.status = s.status;
  r.message = cli_text(s.message);
  r.diagnostics = s.diagnostics;
  r.distance_m = cyc.distance_m();
  if (s.states.size() != K + 1) return;  // no trajectory
  r.fuel_kg = s.total_cost;
  r.fuel_l_per_100km = s.total_cost / r.fuel_density_kg_per_l / (r.distance_m / 1e5);
  r.final_soc = s.states.back()[0];
  std::vector<double> t(K + 1), v(K + 1), g(K + 1, nan()), u(K + 1, nan()), soc(K + 1),
      th(K + 1, nan());
  r.controls.clear();
  for (std::size_t k = 0; k <= K; ++k) {
    t[k] = static_cast<double>(k) * cyc.dt_s;
    v[k] = k < K ? cyc.stages[k].speed_mps : nan();
    soc[k] = s.states[k][0];
    if constexpr (N == 2) th[k] = s.states[k][1];
    if (k < K) {
      u[k] = s.controls[k][0];
      if constexpr (std::tuple_size_v<typename decltype(s.controls)::value_type> == 2)
        g[k] = s.controls[k][1];
      else
        g[k] = cyc.stages[k].gear;
      r.controls.push_back({u[k], g[k]});
    }
  }
  (void)gear_ctrl;
  if (has_temp) {
    r.peak_temp_C = *std::max_element(th.begin(), th.end());
    r.min_temp_C = *std::min_element(th.begin(), th.end());
    r.final_temp_C = th.back();
  }
  r.columns = {{"time_s", t}, {"speed_mps", v}, {"gear", g},
               {"u", u},      {"soc", soc},     {"temp_C", th}};
  // the SOC interval from which the target is reachable, per stage: the boundary lines with the
  // boundary-line method, the reachable grid points' range otherwise
  const Diagnostics& dg = s.diagnostics;
  const bool lines = dg.boundary_lo.size() == K + 1;
  if (lines || dg.reachable_lo.size() == K + 1) {
    r.columns.push_back({"reachable_soc_lo", lines ? dg.boundary_lo : dg.reachable_lo});
    r.columns.push_back({"reachable_soc_hi", lines ? dg.boundary_hi : dg.reachable_hi});
  }
  for (std::size_t j = 0; j < s.signal_names.size(); ++j) {
    if (s.signal_names[j] == "gear") continue;
    std::vector<double> col(K + 1, nan());
    for (std::size_t k = 0; k < K; ++k) col[k] = s.signals[j][k];
    r.columns.push_back({s.signal_names[j], col});
  }
}

template <std::size_t C>
ControlGrid<C> controls(const StudySettings& st, const ParallelHev& hev) {
  if constexpr (C == 1) {
    (void)hev;
    return ControlGrid<1>(Axis::uniform(-1, 1, st.control_points));
  } else {
    std::vector<double> gears;
    for (int g = 1; g <= hev.transmission.gears(); ++g) gears.push_back(g);
    ControlGrid<2> cg(Axis::uniform(-1, 1, st.control_points), Axis::breakpoints(gears));
    cg.set_discrete(1);
    return cg;
  }
}

template <class Model>
Problem<Model> soc_problem(const Model& m, const DriveCycle& cyc, const StudySettings& st,
                           const ParallelHev& hev) {
  return Problem<Model>{.model = m,
                        .states = Grid<1>(Axis::uniform(st.soc_lo, st.soc_hi, st.soc_points)),
                        .controls = controls<Model::control_dim>(st, hev),
                        .exogenous = cyc.stages,
                        .dt_s = {cyc.dt_s},
                        .target = {{st.soc_final_lo}, {st.soc_final_hi}}};
}

template <class Model>
Problem<Model> soc_temp_problem(const Model& m, const DriveCycle& cyc, const StudySettings& st,
                                const ParallelHev& hev) {
  return Problem<Model>{
      .model = m,
      .states = Grid<2>(Axis::uniform(st.soc_lo, st.soc_hi, st.soc_points),
                        Axis::uniform(st.temp_lo_C, st.temp_hi_C, st.temp_points)),
      .controls = controls<Model::control_dim>(st, hev),
      .exogenous = cyc.stages,
      .dt_s = {cyc.dt_s},
      .target = {{st.soc_final_lo, st.temp_final_lo_C}, {st.soc_final_hi, st.temp_final_hi_C}}};
}

/// The maps are extrapolated linearly outside their breakpoints (Table1D): checks that the
/// battery's V_oc and resistances stay positive over the SOC grid [soc_lo, soc_hi] (a piecewise
/// linear function is smallest at a breakpoint or an end, so those are where it is checked).
inline void check_battery_range(const BatteryElectric& b, double soc_lo, double soc_hi) {
  const std::pair<const char*, const Table1D*> tables[] = {{"voc_V", &b.open_circuit_V},
                                                           {"r_dis_ohm", &b.r_discharge_ohm},
                                                           {"r_chg_ohm", &b.r_charge_ohm}};
  for (const auto& [name, tb] : tables) {
    std::vector<double> at = {soc_lo, soc_hi};
    for (double s : tb->axis().points())
      if (s > soc_lo && s < soc_hi) at.push_back(s);
    for (double s : at) {
      const double v = (*tb)(s);
      if (v > 0) continue;
      const bool out = s < tb->axis().lo() || s > tb->axis().hi();
      dpems::detail::fail_input(
          std::string("battery table ") + name,
          "a positive value at every SOC of the grid [" + dpems::detail::num(soc_lo) + ", " +
              dpems::detail::num(soc_hi) + "]",
          dpems::detail::num(v) + " at SOC " + dpems::detail::num(s) +
              (out ? " (extrapolated beyond the table's SOC range [" +
                         dpems::detail::num(tb->axis().lo()) + ", " +
                         dpems::detail::num(tb->axis().hi()) + "])"
                   : ""),
          "extend the battery table over the SOC grid, or narrow the grid (the vehicle file's "
          "grids/soc min and max)");
    }
  }
}

/// The engine efficiency is extrapolated linearly outside the map's speeds: checks that it is
/// in (0, 1] at every crank speed of the cycle where the engine can deliver torque (at or above
/// idle, T_max > 0), in the cycle's gears or, with gear control, in every gear. A map that
/// starts above idle with a steep first segment would otherwise give negative fuel.
inline void check_engine_on_cycle(const DriveCycle& cyc, bool gear_control,
                                  const ParallelHev& hev) {
  const Engine& e = hev.engine;
  for (std::size_t k = 0; k < cyc.size(); ++k) {
    const CycleStage& w = cyc.stages[k];
    const int g0 = gear_control ? 1 : w.gear, g1 = gear_control ? hev.transmission.gears() : w.gear;
    for (int g = g0; g <= g1; ++g) {
      const double wc = hev.transmission.ratio(g) * hev.vehicle.wheel_speed_rad_s(w.speed_mps);
      if (!(wc >= e.idle_speed_rad_s) || !(e.max_torque_Nm(wc) > 0)) continue;
      const double eta = e.efficiency(wc);
      if (eta > 0 && eta <= 1) continue;
      const Axis& ax = e.efficiency.axis();
      dpems::detail::fail_input(
          "engine map eta_internal",
          "an efficiency in (0, 1] at every engine speed of the cycle (idle " +
              dpems::detail::num(e.idle_speed_rad_s) + " rad/s and above)",
          dpems::detail::num(eta) + " at " + dpems::detail::num(wc) + " rad/s (stage " +
              std::to_string(k) + ", gear " + std::to_string(g) +
              "), extrapolated beyond the map's speeds [" + dpems::detail::num(ax.lo()) + ", " +
              dpems::detail::num(ax.hi()) + "]",
          "add map rows that cover the engine speeds from idle to the cycle's highest");
    }
  }
}

/// Stages of the cycle whose gear turns the engine above its map's highest speed, where it
/// gives no torque (Engine::feasible): how many, and the fastest.
struct OverSpeed {
  std::size_t stages = 0, stage = 0;
  int gear = 0;
  double w_rad_s = 0;
};
inline OverSpeed engine_over_speed(const DriveCycle& cyc, const ParallelHev& hev) {
  OverSpeed o;
  for (std::size_t k = 0; k < cyc.size(); ++k) {
    const CycleStage& w = cyc.stages[k];
    if (w.gear < 1) continue;
    const double wc = hev.transmission.ratio(w.gear) * hev.vehicle.wheel_speed_rad_s(w.speed_mps);
    if (!(wc > hev.engine.max_speed_rad_s())) continue;
    ++o.stages;
    if (wc > o.w_rad_s) o.w_rad_s = wc, o.stage = k, o.gear = w.gear;
  }
  return o;
}

/// A stage steeper than any test cycle's (US06 peaks at 3.8 m/s^2, urban cycles below 2): a
/// cycle in km/h read as m/s is 3.6 times as steep, so the unit is named beside the hint.
/// A gentler stage at a speed where it asks more power per kg than test cycles (WLTC class 3
/// up to 21 W/kg) is named too: a 30 km/h delivery trace in km/h read as m/s reaches 35.
inline std::string kmh_note(const CycleStage& w) {
  const double av = w.accel_mps2 * w.speed_mps;  // W per kg to accelerate
  if (std::abs(w.accel_mps2) > 2.5)
    return "; or the cycle's speed unit: " + dpems::detail::num(w.accel_mps2, 3) +
           " m/s^2 is steeper than most test cycles' (urban ones stay below 2), and a cycle in "
           "km/h read as m/s is 3.6 times as steep (divide its speeds by 3.6)";
  if (av > 25)
    return "; or the cycle's speed unit: " + dpems::detail::num(w.accel_mps2, 3) + " m/s^2 at " +
           dpems::detail::num(w.speed_mps * 3.6, 4) + " km/h takes " + dpems::detail::num(av, 3) +
           " W per kg of vehicle, more than test cycles ask (WLTC class 3: up to 21), and a "
           "cycle in km/h read as m/s asks 13 times as much (divide its speeds by 3.6)";
  return "";
}

/// Why no torque split follows stage k of the cycle, or "" when one does (a scan of 401 splits
/// u in [-1, 1], in the stage's gear or, with gear control, in every gear, and of 41 SOC values
/// over [soc_lo, soc_hi]): the demand at the crankshaft against what the engine and the motor
/// can give there, or the motor's electric power against what the battery delivers within its
/// current limits. Causes that depend on the path (the SOC or temperature reached) are not
/// diagnosed here.
inline std::string stage_infeasibility(const ParallelHev& hev, const DriveCycle& cyc, std::size_t k,
                                       bool gear_control, double soc_lo, double soc_hi) {
  const CycleStage& w = cyc.stages[k];
  const int g0 = gear_control ? 1 : w.gear, g1 = gear_control ? hev.transmission.gears() : w.gear;
  std::vector<double> powers;  // the motor's electric power of every feasible split
  for (int g = g0; g <= g1; ++g)
    for (int i = 0; i <= 400; ++i) {
      const Powertrain p = hev.powertrain(-1.0 + i / 200.0, g, w);
      if (p.feasible) powers.push_back(p.motor_power_W);
    }
  const std::string where = "stage " + std::to_string(k) +
                            " (v = " + dpems::detail::num(w.speed_mps * 3.6) +
                            " km/h, a = " + dpems::detail::num(w.accel_mps2) + " m/s^2, gear ";
  if (!powers.empty()) {
    double best_dis = -1e300, best_chg = 1e300;  // the battery's reach over the SOC grid
    for (int j = 0; j <= 40; ++j) {
      const double soc = soc_lo + (soc_hi - soc_lo) * j / 40.0;
      for (double P : powers)
        if (hev.battery_point(soc, P).feasible) return "";
      const BatteryElectric& b = hev.battery;
      const double V = b.open_circuit_V(soc), Rd = b.r_discharge_ohm(soc);
      const double Rc = b.r_charge_ohm(soc);
      const double Id = std::min(b.max_discharge_A, V / (2 * Rd));
      const double Ic = b.max_charge_A / b.charge_efficiency;
      best_dis = std::max(best_dis, V * Id - Rd * Id * Id);
      best_chg = std::min(best_chg, -(V * Ic + Rc * Ic * Ic));
    }
    const auto [lo, hi] = std::minmax_element(powers.begin(), powers.end());
    std::string over_speed;  // the engine cannot help above its map (in the stage's gear)
    const double wg = hev.transmission.ratio(g1) * hev.vehicle.wheel_speed_rad_s(w.speed_mps);
    if (!gear_control && wg > hev.engine.max_speed_rad_s())
      over_speed = "; the engine gives no torque here: " + dpems::detail::num(wg) +
                   " rad/s is above its map's highest speed, " +
                   dpems::detail::num(hev.engine.max_speed_rad_s()) + " rad/s";
    return where + (gear_control ? "any" : std::to_string(w.gear)) +
           "): the battery cannot follow the cycle; the feasible torque splits need " +
           dpems::detail::num(*lo / 1e3) + ".." + dpems::detail::num(*hi / 1e3) +
           " kW at the motor, the pack delivers " + dpems::detail::num(best_chg / 1e3) + ".." +
           dpems::detail::num(best_dis / 1e3) + " kW within its current limits (" +
           dpems::detail::num(hev.battery.max_discharge_A) + " A discharging, " +
           dpems::detail::num(hev.battery.max_charge_A) + " A charging) over the SOC grid [" +
           dpems::detail::num(soc_lo) + ", " + dpems::detail::num(soc_hi) + "]" + over_speed +
           (over_speed.empty() ? ". Hint: check the battery's current limits, cells and capacity "
                                 "units" +
                                     kmh_note(w)
                               : ". Hint: add engine map rows up to the engine's maximum speed, "
                                 "or check the gears; else the battery's current limits");
  }
  const int g = gear_control ? g1 : w.gear;  // the top gear: the lowest crank speed
  const Powertrain p = hev.powertrain(0.0, g, w);
  const double wc = p.crank_speed_rad_s, T = p.total_torque_Nm;
  std::string why = where + std::to_string(g) + (gear_control ? " and every lower one" : "") +
                    "): no torque split follows the cycle; ";
  if (w.speed_mps > 0 && hev.transmission.ratio(g) == 0.0 && p.wheel_torque_Nm > 0)
    return why + "the vehicle moves and needs traction in gear 0 (clutch open)";
  const Axis& mx = hev.motor.efficiency.x_axis();
  const double motor_T =
      wc >= mx.lo() && wc <= mx.hi()
          ? std::min(hev.motor.max_torque_Nm(wc), hev.motor.efficiency.y_axis().hi())
          : 0.0;
  const Engine& e = hev.engine;
  const double engine_T =
      wc >= e.idle_speed_rad_s && wc <= e.max_speed_rad_s() ? e.max_torque_Nm(wc) : 0.0;
  why += "it needs " + dpems::detail::num(T) + " N m at the crankshaft at " +
         dpems::detail::num(wc) + " rad/s; the motor gives at most " + dpems::detail::num(motor_T) +
         " N m there (its map covers " + dpems::detail::num(mx.lo()) + ".." +
         dpems::detail::num(mx.hi()) + " rad/s), the engine " + dpems::detail::num(engine_T) +
         " N m (from idle " + dpems::detail::num(e.idle_speed_rad_s) + " to " +
         dpems::detail::num(e.max_speed_rad_s()) + " rad/s, its map's highest speed)";
  if (T > 0 && wc > e.max_speed_rad_s() && wc <= mx.hi())
    why +=
        ". Hint: the crank speed is beyond the engine map: add map rows up to the engine's "
        "maximum speed, or check the gears, the ratios and the cycle's speed unit (m/s)";
  else if (T > 0 && wc > mx.hi())
    why +=
        ". Hint: the crank speed is beyond the motor map: check the gear ratios, the wheel "
        "radius and the cycle's speed unit (m/s)";
  else if (T > 0)
    why += ". Hint: check the cycle's accelerations and the vehicle's mass and torque limits" +
           kmh_note(w);
  return why;
}

/// The first stage the powertrain and battery cannot follow (its stage_infeasibility), or "".
inline std::string cycle_infeasibility(const ParallelHev& hev, const DriveCycle& cyc,
                                       bool gear_control, double soc_lo, double soc_hi) {
  for (std::size_t k = 0; k < cyc.size(); ++k) {
    std::string why = stage_infeasibility(hev, cyc, k, gear_control, soc_lo, soc_hi);
    if (!why.empty()) return why;
  }
  return "";
}

/// The cells of a grid of `points` over [lo, hi] that the target [tlo, thi] spans.
inline double target_cells(double lo, double hi, std::size_t points, double tlo, double thi) {
  return dpems::detail::target_cells(Axis::uniform(lo, hi, points), tlo, thi);
}

/// The grid points over [lo, hi] for a target [tlo, thi] `cells` cells wide (0: it does not
/// overlap the grid).
inline std::size_t points_for_cells(double lo, double hi, double tlo, double thi,
                                    double cells = 3) {
  const double w = std::min(thi, hi) - std::max(tlo, lo);
  // (less a rounding slack: a trial's [0.55, 0.565] on [0.4, 0.7] is 60 cells of 0.005 at 61
  // points, computed as 60.000000000000007, and the hint asked for 62 points)
  return w > 0 ? static_cast<std::size_t>(std::ceil(cells * (hi - lo) / w - 1e-9)) + 1 : 0;
}

/// A width in grid cells, for messages ("1 cell", "2.5 cells").
inline std::string cells(double c) {
  const double v = std::round(c * 100) / 100;
  return dpems::detail::num(v) + (v == 1 ? " cell" : " cells");
}

/// The SOC cell and the temperature cell of the reference grids (61 points over [0.4, 0.7],
/// 41 over [10, 30] degC), which see the reference targets: coarser cells diffuse the level
/// set of the slow battery states (3 to 11 temperature points lose study C's target).
inline constexpr double reference_soc_cell = 0.005, reference_temp_cell_C = 0.5;

/// The targets' widths in grid cells, for a hint: "the SOC target is 2 cells of the SOC grid
/// wide, the temperature target 20 cells of the temperature grid" (a point target: "a point").
inline std::string target_widths(const StudySettings& st, bool temp) {
  const auto width = [](double lo, double hi, std::size_t n, double tlo, double thi) {
    return thi > tlo ? cells(target_cells(lo, hi, n, tlo, thi))
                     : std::string("a point (solved as the cell around it)");
  };
  std::string s = "the SOC target is " +
                  width(st.soc_lo, st.soc_hi, st.soc_points, st.soc_final_lo, st.soc_final_hi) +
                  (st.soc_final_hi > st.soc_final_lo ? " of the SOC grid wide" : "");
  if (temp)
    s += ", the temperature target " +
         width(st.temp_lo_C, st.temp_hi_C, st.temp_points, st.temp_final_lo_C, st.temp_final_hi_C) +
         (st.temp_final_hi_C > st.temp_final_lo_C ? " of the temperature grid" : "");
  return s;
}

/// The grid options of a finer grid: each axis whose target is under three cells wide, or
/// whose cells are coarser than the reference grids', with the points that fix both ("" when
/// no axis is: a finer grid then means more points than the reference's).
inline std::string finer_grid(const StudySettings& st, bool temp) {
  const auto axis = [](const char* option, double lo, double hi, std::size_t n, double tlo,
                       double thi, double cell) -> std::string {
    const auto fine = static_cast<std::size_t>(std::ceil((hi - lo) / cell - 1e-9)) + 1;
    const std::size_t want = std::max(points_for_cells(lo, hi, tlo, thi), fine);
    return want > n ? std::string(option) + " " + std::to_string(want) : std::string();
  };
  std::string s = axis("--soc-points", st.soc_lo, st.soc_hi, st.soc_points, st.soc_final_lo,
                       st.soc_final_hi, reference_soc_cell);
  if (temp) {
    const std::string t = axis("--temp-points", st.temp_lo_C, st.temp_hi_C, st.temp_points,
                               st.temp_final_lo_C, st.temp_final_hi_C, reference_temp_cell_C);
    if (!t.empty()) s += (s.empty() ? "" : " ") + t;
  }
  return s;
}

/// "refine the grid: --soc-points 151 (...)", or the advice to double it when it is as fine
/// as the reference's. `others`: name the axes finer_grid leaves too (for a grid error of
/// unknown cause: a trial's van needed finer SOC cells where the hint named the temperature).
inline std::string refine_hint(const StudySettings& st, bool temp, bool others = false) {
  const std::string f = finer_grid(st, temp);
  if (!f.empty()) {
    std::string other;
    if (others && f.find("--soc-points") == std::string::npos)
      other = "--soc-points " + std::to_string(2 * st.soc_points - 1);
    if (others && temp && f.find("--temp-points") == std::string::npos)
      other = "--temp-points " + std::to_string(2 * st.temp_points - 1);
    return "refine the grid: " + f +
           " (targets three cells wide or more, cells no coarser than the reference grids' "
           "0.005 SOC and 0.5 degC)" +
           (other.empty() ? std::string()
                          : "; if that leaves the result as it is, " + other +
                                " (twice as fine): which axis limits the accuracy depends on "
                                "the vehicle");
  }
  return std::string("run it again with about twice the --soc-points") +
         (temp ? " and --temp-points" : "") + " and compare";
}

/// A study whose trajectory meets its constraints but whose grid did not see the target from
/// x0 (Status::suboptimal): the engine's hint said in the study program's options. B inherits
/// A's status: its temperature follows A's controls. True when the study has its trajectory.
inline bool explain_suboptimal(StudyResult& r, const StudySettings& st,
                               const StudyResult* a = nullptr) {
  if (a && a->status == Status::suboptimal && r.status == Status::optimal) {
    r.status = Status::suboptimal;
    r.message = "along study A's controls, which are suboptimal: " + a->message;
    return true;
  }
  if (r.status != Status::suboptimal) return r.status == Status::optimal;
  if (a) return true;  // (the hint is A's)
  const auto h = r.message.find(" Hint: ");
  if (h != std::string::npos) r.message.resize(h);
  const bool temp = r.study.rfind('C', 0) == 0;
  r.message += " Hint: " + target_widths(st, temp) + "; " + refine_hint(st, temp);
  if (!temp) r.message += ", or use --final-state boundary-line";
  return true;
}

/// A study without an optimum whose cycle the vehicle can follow at every stage: a grid
/// coarser than the reference's can lose a target that a finer one reaches (11 SOC points on
/// study C), and a policy-based forward can miss one the value-based forward meets.
inline void explain_grid_failure(StudyResult& r, const StudySettings& st) {
  const bool temp = r.study.rfind('C', 0) == 0;
  // the start on (or within a cell of) a grid edge: a path that leaves the grid for one stage
  // is lost, whatever the grid's fineness (a trial's --soc0 0.3 on a grid from 0.3)
  std::string edge;
  const double cell = (st.soc_hi - st.soc_lo) / static_cast<double>(st.soc_points - 1);
  if (st.soc0 <= st.soc_lo + cell || st.soc0 >= st.soc_hi - cell)
    edge = "the start SOC " + dpems::detail::num(st.soc0) +
           " lies within a cell of the SOC grid's " +
           (st.soc0 <= st.soc_lo + cell ? "lower edge " + dpems::detail::num(st.soc_lo)
                                        : "upper edge " + dpems::detail::num(st.soc_hi)) +
           ", where a path that leaves the grid for one stage is lost: widen the grid "
           "(/grids/soc/min and max of the vehicle file) well beyond the start; ";
  // controls: the few that keep the path in reach can fall between the control points (a
  // trial's pack reached the target at 201 control points, not at 21 or 41)
  const std::string controls =
      "a control grid too coarse can miss the controls that keep the target in reach: "
      "--control-points " +
      std::to_string(2 * st.control_points - 1) + " (twice as fine)";
  if (r.status == Status::target_unreachable && !finer_grid(st, temp).empty())
    r.message +=
        ". Hint: every stage of the cycle can be followed, and a grid this coarse can "
        "lose a target that a finer one reaches (" +
        target_widths(st, temp) + "): " + edge + refine_hint(st, temp) + "; " + controls +
        "; if finer grids lose it too, the target itself is out of reach for this "
        "vehicle on this cycle (compare the targets with where the path ends)";
  else if (r.status == Status::target_unreachable)
    r.message +=
        ". Hint: every stage of the cycle can be followed, and the state grid is as "
        "fine as the reference's: " +
        edge + controls +
        "; if that loses it too, the target itself is out of reach for this vehicle "
        "on this cycle (compare the targets with where the path ends)";
  else if (r.status == Status::target_missed && r.diagnostics.forward_mode == ForwardMode::policy)
    r.message +=
        ". Hint: the value-based forward re-minimises at the simulated state and "
        "meets targets the policy-based one misses: --forward value (or auto)";
}

/// The engine's generic hint for an unreachable target names C++ options; phev_study gives
/// its own, in its options' terms.
inline void strip_engine_hint(StudyResult& r) {
  if (r.status != Status::target_unreachable) return;
  const auto h = r.message.find(". Hint: ");
  if (h != std::string::npos) r.message.resize(h);
}

/// A study that found no optimum: its message gains the first stage the powertrain cannot
/// follow at all, if there is one (otherwise the battery, its limits or the target are the
/// cause, and the engine's message stands alone).
inline void explain_failure(StudyResult& r, const ParallelHev& hev, const DriveCycle& cyc,
                            const StudySettings& st, const StudyResult* a = nullptr) {
  if (explain_suboptimal(r, st, a)) return;
  strip_engine_hint(r);
  const std::string why = cycle_infeasibility(hev, cyc, st.gear_control, st.soc_lo, st.soc_hi);
  if (!why.empty())
    r.message += "; the first stage the vehicle cannot follow at any SOC: " + why;
  else
    explain_grid_failure(r, st);
}

inline void check_cycle(const DriveCycle& cyc, bool gear_control, const ParallelHev& hev) {
  if (cyc.size() == 0)
    dpems::detail::fail_input("drive cycle", "at least one stage", "an empty cycle", "");
  if (!gear_control && !cyc.has_gears)
    dpems::detail::fail_input("drive cycle " + cyc.name, "a gear per stage",
                              "a cycle without gears",
                              "apply a ShiftRule, or let the DP pick the gear (gear_control)");
  if (!gear_control) {  // with gear control the DP picks the gear: the cycle's are not used
    const int top = hev.transmission.gears();
    for (std::size_t k = 0; k < cyc.size(); ++k)
      if (cyc.stages[k].gear < 0 || cyc.stages[k].gear > top)
        dpems::detail::fail_input(
            "drive cycle " + cyc.name + " stage " + std::to_string(k),
            "a gear in 0.." + std::to_string(top) + " (the transmission's gears)",
            std::to_string(cyc.stages[k].gear),
            "use the vehicle's gears (0 = clutch open), or let the DP pick the gear "
            "(--gear-control)");
  }
  check_engine_on_cycle(cyc, gear_control, hev);
}

/// What every parallel study checks first: the settings, the cycle (gears, engine map on it),
/// the battery over the grid.
inline void check_inputs(const ParallelHev& hev, const DriveCycle& cyc, const StudySettings& st) {
  st.validate();
  check_cycle(cyc, st.gear_control, hev);
  check_battery_range(hev.battery, st.soc_lo, st.soc_hi);
}

/// Everything `solve(p, x0, opt)` checks before its first backward stage, without solving: the
/// problem, the options, the final-state method, x0 and the memory estimate (with the tables
/// solve() would keep). Lets a study program refuse a study before any other study ran.
template <class M>
void preflight(const Problem<M>& p, const State<M::state_dim>& x0, Options opt,
               const std::string& study) {
  p.validate();
  opt.validate();
  if (opt.final_state == FinalStateMethod::boundary_line && M::state_dim != 1)
    dpems::detail::fail_input(
        "study " + study + ": final-state method", "boundary-line only for one state (study A)",
        std::to_string(M::state_dim) + " states", "use level-set or auto for study C");
  dpems::detail::check_x0(p, x0);
  if (resolve_forward_mode(p, opt) == ForwardMode::value) {
    opt.forward = ForwardMode::value;
    opt.keep_cost_to_go = true;
  }
  const std::size_t limit = dpems::detail::memory_limit(opt), mem = estimate_memory(p, opt).total();
  if (limit && mem > limit)
    dpems::detail::fail_input(
        "study " + study,
        "an estimated peak memory within the limit of " + std::to_string(limit) + " bytes",
        std::to_string(mem) + " bytes for " + std::to_string(p.states.size()) + " grid points x " +
            std::to_string(p.controls.size()) + " controls x " + std::to_string(p.stages()) +
            " stages",
        "use fewer --soc-points, --temp-points or --control-points");
}

inline Options options_a(const StudySettings& st) {
  Options opt = st.options;
  if (st.accurate_final_state) opt.final_state = FinalStateMethod::boundary_line;
  return opt;
}
inline Options options_c(const StudySettings& st) {
  Options opt = st.options;
  if (st.accurate_final_state) opt.final_state = FinalStateMethod::level_set;
  return opt;
}
inline BatteryElectricByTemp coupled_pack(const StudySettings& st) {
  if (st.coupled_pack) return *st.coupled_pack;
  if (st.coupled_cell_csv.empty())
    dpems::detail::fail_input("coupled_cell_csv", "the path of li_ion_cell_by_temperature.csv",
                              "an empty path", "set StudySettings::coupled_cell_csv");
  return BatteryElectricByTemp::from_csv(st.coupled_cell_csv, st.coupled_cells_in_series);
}

/// The relative difference between a study's fuel and the cost-to-go its grid gave the start
/// above which phev_study warns (docs/results.md, "Grid error"): 1.8 % at most on the reference
/// studies, 5-11 % where a one-cell target left the fuel 3-19 % above a fine grid's.
inline constexpr double grid_gap_warn = 0.03;

/// The warning for a study whose pack temperature peaks above 80 degC ("" otherwise): no
/// lithium-ion cell survives that (a re-trial's thermal mass in kg per tonne gave study B a
/// 663 degC peak, reported optimal without a word).
inline std::string pack_temperature_warning(const StudyResult& r) {
  if (!std::isfinite(r.peak_temp_C) || !(r.peak_temp_C > 80)) return "";
  return "study " + r.study + ": the pack's temperature peaks at " +
         dpems::detail::num(r.peak_temp_C, 4) +
         " degC, above what lithium-ion cells survive (about 60 degC): the result says little "
         "about a real pack. Hint: check the vehicle file's thermal data for a unit slip "
         "(/thermal/mass_kg in kg, specific_heat_J_per_kgK in J/(kg K), air_flow_m3_s in "
         "m^3/s), and the battery's resistances";
}

/// The warning for a study whose fuel departs from the cost-to-go its grid gave x0 by more
/// than grid_gap_warn ("" otherwise, and for a study without a trajectory).
inline std::string grid_gap_warning(const StudyResult& r, const StudySettings& st) {
  const double j0 = r.diagnostics.start_cost, f = r.fuel_kg;
  if (r.status != Status::optimal || !std::isfinite(j0) || !std::isfinite(f) || !(f > 0)) return "";
  // (a start whose cost-to-go mixes in the infeasible cost's marker has nothing to compare)
  if (j0 >= 0.1 * r.diagnostics.infeasible_cost) return "";
  const double gap = std::abs(j0 - f) / f;
  if (!(gap > grid_gap_warn)) return "";
  const bool temp = r.study.rfind('C', 0) == 0;
  const FinalStateMethod method = temp ? options_c(st).final_state : options_a(st).final_state;
  std::string hint = target_widths(st, temp) + "; " + refine_hint(st, temp, true);
  if (method == FinalStateMethod::penalty)  // (its bias shrinks only on far finer grids)
    hint =
        "use --final-state level-set: the penalty method's bias on coarse grids shrinks only "
        "on far finer ones (docs/final-state.md); or " +
        hint;
  if (!temp && method == FinalStateMethod::level_set)
    hint += ", or use --final-state boundary-line";
  return "study " + r.study + ": its fuel (" + dpems::detail::num(f, 4) + " kg) differs by " +
         dpems::detail::num(100 * gap, 2) + " % from the cost-to-go its grid gave the start (" +
         dpems::detail::num(j0, 4) +
         " kg): the grid is coarse for this problem, and the fuel can be several per cent "
         "from a finer grid's (above it; or below, where the grid widened the target). Hint: " +
         hint;
}

/// The warning for an optimal study whose final SOC or temperature lies outside the target as
/// the user gave it (the grid widened it to a cell, docs/theory.md, "Targets"): the fuel is then
/// that of a path that ends elsewhere, below the target's optimum when it ends lower.
inline std::string target_met_warning(const StudyResult& r, const StudySettings& st) {
  if (r.status != Status::optimal) return "";
  const double tol = 1e-9;
  std::string out;
  const auto check = [&](const char* what, double x, double lo, double hi, const char* unit,
                         const char* option) {
    if (!std::isfinite(x) || (x >= lo - tol && x <= hi + tol)) return;
    out += std::string(out.empty() ? "" : "; ") + "its final " + what + " " +
           dpems::detail::num(x, 4) + unit + " lies outside the target [" + dpems::detail::num(lo) +
           ", " + dpems::detail::num(hi) + "]" + unit +
           " (the grid widened it to one cell: use more " + option + ")";
  };
  check("SOC", r.final_soc, st.soc_final_lo, st.soc_final_hi, "", "--soc-points");
  if (r.study.rfind('C', 0) == 0)
    check("temperature", r.final_temp_C, st.temp_final_lo_C, st.temp_final_hi_C, " degC",
          "--temp-points");
  if (out.empty()) return "";
  return "study " + r.study + ": " + out +
         "; its fuel is that of a path ending there, not of one that meets the target (lower "
         "when the SOC ends below it)";
}
/// The warnings phev_study prints after a study's solve (a target missed by the trajectory, a
/// coarse grid, an implausible pack temperature), one text each.
inline std::vector<std::string> solve_warnings(const StudyResult& r, const StudySettings& st) {
  std::vector<std::string> w;
  if (!r.fallback.empty())
    w.push_back("study " + r.study +
                ": solved with the level set: --final-state auto's boundary line cannot follow "
                "this vehicle (" +
                cli_text(r.fallback.substr(0, r.fallback.find(". Hint:"))) +
                "). Hint: the level set's result is the optimum as well; --final-state "
                "boundary-line shows the error");
  for (std::string t :
       {target_met_warning(r, st), grid_gap_warning(r, st), pack_temperature_warning(r)})
    if (!t.empty()) w.push_back(std::move(t));
  return w;
}

}  // namespace detail

/// Checks everything study A needs (settings, cycle, grid, memory) without solving; throws
/// InvalidInput as run_study_a would, but before any study ran.
inline void check_study_a(const ParallelHev& hev, const DriveCycle& cyc, const StudySettings& st) {
  detail::check_inputs(hev, cyc, st);
  const Options opt = detail::options_a(st);
  auto check = [&](auto model) {
    detail::preflight(detail::soc_problem(model, cyc, st, hev), {st.soc0}, opt, "A");
  };
  if (st.gear_control)
    check(SocModel<2>{hev});
  else
    check(SocModel<1>{hev});
}

/// The same for study C (with st.coupled_battery: also reads and validates the cell table).
inline void check_study_c(const ParallelHev& hev, const DriveCycle& cyc, const StudySettings& st) {
  detail::check_inputs(hev, cyc, st);
  const Options opt = detail::options_c(st);
  const std::string name = st.coupled_battery ? "C-coupled" : "C";
  auto check = [&](auto model) {
    detail::preflight(detail::soc_temp_problem(model, cyc, st, hev), {st.soc0, st.temp0_C}, opt,
                      name);
  };
  if (st.coupled_battery) {
    const BatteryElectricByTemp pack = detail::coupled_pack(st);
    if (st.gear_control)
      check(SocTempCoupledModel<2>{hev, pack});
    else
      check(SocTempCoupledModel<1>{hev, pack});
  } else if (st.gear_control) {
    check(SocTempModel<2>{hev});
  } else {
    check(SocTempModel<1>{hev});
  }
}

/// An upper bound of a feasible total fuel cost over the cycle (kg): the engine's highest
/// full-load fuel rate over its speed breakpoints, for the whole cycle duration. An
/// Options::infeasible_cost below it can make infeasible arcs look cheaper than feasible ones.
inline double fuel_cost_bound_kg(const ParallelHev& hev, const DriveCycle& cyc) {
  double rate = 0;
  for (double w : hev.engine.max_torque_Nm.axis().points())
    rate = std::max(rate, hev.engine.fuel_rate_kg_s(hev.engine.max_torque_Nm(w), w));
  return rate * cyc.duration_s();
}

/// Study A: DP with state SOC.
inline StudyResult run_study_a(const ParallelHev& hev, const DriveCycle& cyc,
                               const StudySettings& st) {
  detail::check_inputs(hev, cyc, st);
  const auto t0 = std::chrono::steady_clock::now();
  StudyResult r;
  r.study = "A";
  r.description = "DP, state SOC";
  r.fuel_density_kg_per_l = st.fuel_density_kg_per_l;
  Options opt = detail::options_a(st);
  auto run = [&](auto model) {
    const auto p = detail::soc_problem(model, cyc, st, hev);
    auto solved = [&] {
      try {
        return solve(p, {st.soc0}, opt);
      } catch (const InvalidInput& e) {
        // --final-state auto: where the boundary line's search cannot follow the vehicle (a
        // control feasible at one end of the bounds only), the level set solves it (a trial's
        // valid vehicle stopped with the error, exit 2)
        const std::string m = e.what();
        if (!st.accurate_final_state || m.find("boundary line, stage") == std::string::npos) throw;
        opt.final_state = FinalStateMethod::level_set;
        r.fallback = m.substr(m.find("boundary line, stage"));
        return solve(p, {st.soc0}, opt);
      }
    };
    const auto s = solved();
    detail::fill(r, s, cyc, false, st.gear_control);
    detail::explain_failure(r, hev, cyc, st);
    r.soc_points = st.soc_points;
    r.control_points = p.controls.size();
    r.stages = p.stages();
    r.evaluations = p.states.size() * p.controls.size() * p.stages();
  };
  if (st.gear_control)
    run(SocModel<2>{hev});
  else
    run(SocModel<1>{hev});
  r.description += std::string(", ") + to_string(opt.final_state);
  r.wall_s = dpems::detail::seconds_since(t0);
  return r;
}

/// Study B: the battery temperature simulated from temp0 along study A's controls.
inline StudyResult run_study_b(const ParallelHev& hev, const DriveCycle& cyc,
                               const StudySettings& st, const StudyResult& a) {
  const auto t0 = std::chrono::steady_clock::now();
  StudyResult r;
  r.study = "B";
  r.description = "temperature along A's optimum";
  r.fuel_density_kg_per_l = st.fuel_density_kg_per_l;
  if (a.controls.size() != cyc.size()) {
    r.status = a.status;
    r.message = "study A has no trajectory: " + a.message;
    return r;
  }
  const SocTempModel<2> m{hev};
  // simulate needs a problem for the model and the stages; grids are unused by simulate.
  const auto p = Problem<SocTempModel<2>>{
      .model = m,
      .states = Grid<2>(Axis::uniform(0, 1, 2), Axis::uniform(-100, 200, 2)),
      .controls = ControlGrid<2>(Axis::uniform(-1, 1, 2), Axis::uniform(1, 2, 2)),
      .exogenous = cyc.stages,
      .dt_s = {cyc.dt_s}};
  const auto s = simulate(p, {st.soc0, st.temp0_C}, a.controls);
  detail::fill(r, s, cyc, true, true);
  detail::explain_suboptimal(r, st, &a);
  r.soc_points = a.soc_points;
  r.control_points = a.control_points;
  r.stages = cyc.size();
  r.evaluations = 0;
  r.wall_s = dpems::detail::seconds_since(t0);
  return r;
}

/// Study C: DP with states (SOC, theta), both constrained at the end.
inline StudyResult run_study_c(const ParallelHev& hev, const DriveCycle& cyc,
                               const StudySettings& st) {
  detail::check_inputs(hev, cyc, st);
  const auto t0 = std::chrono::steady_clock::now();
  StudyResult r;
  r.study = st.coupled_battery ? "C-coupled" : "C";
  r.description = st.coupled_battery ? "DP, states SOC and temperature, V_oc and R(SOC, theta)"
                                     : "DP, states SOC and temperature";
  r.fuel_density_kg_per_l = st.fuel_density_kg_per_l;
  const Options opt = detail::options_c(st);
  r.description += std::string(", ") + to_string(opt.final_state);
  auto run = [&](auto model) {
    const auto p = detail::soc_temp_problem(model, cyc, st, hev);
    const auto s = solve(p, {st.soc0, st.temp0_C}, opt);
    detail::fill(r, s, cyc, true, st.gear_control);
    detail::explain_failure(r, hev, cyc, st);
    r.soc_points = st.soc_points;
    r.temp_points = st.temp_points;
    r.control_points = p.controls.size();
    r.stages = p.stages();
    r.evaluations = p.states.size() * p.controls.size() * p.stages();
  };
  if (st.coupled_battery) {
    const BatteryElectricByTemp pack = detail::coupled_pack(st);
    if (st.gear_control)
      run(SocTempCoupledModel<2>{hev, pack});
    else
      run(SocTempCoupledModel<1>{hev, pack});
  } else if (st.gear_control) {
    run(SocTempModel<2>{hev});
  } else {
    run(SocTempModel<1>{hev});
  }
  r.wall_s = dpems::detail::seconds_since(t0);
  return r;
}

// ---- the series hybrid (architecture "series" of a vehicle file) ------------------------------

namespace detail {
inline void check_series_cycle(const DriveCycle& cyc) {
  if (cyc.size() == 0)
    dpems::detail::fail_input("drive cycle", "at least one stage", "an empty cycle", "");
}
/// What every series study checks first: the settings, the cycle, the battery over the grid.
inline void check_series_inputs(const SeriesHev& hev, const DriveCycle& cyc,
                                const StudySettings& st) {
  st.validate();
  check_series_cycle(cyc);
  check_battery_range(hev.battery, st.soc_lo, st.soc_hi);
}
inline ControlGrid<1> series_controls(const StudySettings& st, const SeriesHev& hev) {
  return ControlGrid<1>(Axis::uniform(0.0, hev.genset.max_power_W(), st.control_points));
}
template <class Model>
Problem<Model> series_problem(const Model& m, const DriveCycle& cyc, const StudySettings& st) {
  if constexpr (Model::state_dim == 1)
    return Problem<Model>{.model = m,
                          .states = Grid<1>(Axis::uniform(st.soc_lo, st.soc_hi, st.soc_points)),
                          .controls = series_controls(st, m.hev),
                          .exogenous = cyc.stages,
                          .dt_s = {cyc.dt_s},
                          .target = {{st.soc_final_lo}, {st.soc_final_hi}}};
  else
    return Problem<Model>{
        .model = m,
        .states = Grid<2>(Axis::uniform(st.soc_lo, st.soc_hi, st.soc_points),
                          Axis::uniform(st.temp_lo_C, st.temp_hi_C, st.temp_points)),
        .controls = series_controls(st, m.hev),
        .exogenous = cyc.stages,
        .dt_s = {cyc.dt_s},
        .target = {{st.soc_final_lo, st.temp_final_lo_C}, {st.soc_final_hi, st.temp_final_hi_C}}};
}
/// Why the traction motor cannot follow stage k of the cycle, or "" when it can (a cause that
/// does not depend on the battery: the torque limit or the map's speed range).
inline std::string series_stage_infeasibility(const SeriesHev& hev, const DriveCycle& cyc,
                                              std::size_t k, double soc_lo, double soc_hi) {
  const CycleStage& w = cyc.stages[k];
  const SeriesHev::Traction t = hev.traction(w);
  if (t.feasible) {
    // the bus: the motor and the auxiliary load against the genset's and the battery's most
    // (the battery's at its best SOC of the grid, its current limited as the model limits it)
    const BatteryElectric& b = hev.battery;
    double pb = 0;
    for (int i = 0; i <= 10; ++i) {
      const double soc = soc_lo + (soc_hi - soc_lo) * i / 10.0;
      const double V = b.open_circuit_V(soc), R = b.r_discharge_ohm(soc);
      const double I = std::min(b.max_discharge_A, V / (2 * R));
      pb = std::max(pb, V * I - I * I * R);
    }
    // the pack's highest open-circuit voltage on the grid (a single cell's table: a few V)
    const double v_max = std::max(b.open_circuit_V(soc_lo), b.open_circuit_V(soc_hi));
    const double need = t.motor_power_W + hev.auxiliary_power_W,
                 supply = hev.genset.max_power_W() + pb;
    if (!(need > supply)) return "";
    return "stage " + std::to_string(k) + " (v = " + dpems::detail::num(w.speed_mps * 3.6, 4) +
           " km/h): the electric bus needs " + dpems::detail::num(need, 4) + " W (motor " +
           dpems::detail::num(t.motor_power_W, 4) + " W, auxiliary load " +
           dpems::detail::num(hev.auxiliary_power_W, 4) + " W), more than the genset's " +
           dpems::detail::num(hev.genset.max_power_W(), 4) + " W and the battery's " +
           dpems::detail::num(pb, 4) +
           " W at most together. Hint: check auxiliary_power_W (in W, not kW) and the genset's "
           "and the battery's power" +
           (v_max < 60
                ? " (the pack's open-circuit voltage is at most " + dpems::detail::num(v_max, 4) +
                      " V: a table of one cell needs battery/cells_in_series)"
                : std::string());
  }
  const double wm = t.motor_speed_rad_s;
  const Axis& mx = hev.motor.efficiency.x_axis();
  const double limit = std::min(hev.motor.max_torque_Nm(wm), hev.motor.efficiency.y_axis().hi());
  const std::string where = "stage " + std::to_string(k) +
                            " (v = " + dpems::detail::num(w.speed_mps * 3.6) +
                            " km/h, a = " + dpems::detail::num(w.accel_mps2) +
                            " m/s^2): the traction motor cannot follow the cycle; ";
  if (wm > mx.hi())
    return where + "it turns at " + dpems::detail::num(wm) +
           " rad/s, beyond its efficiency map's speeds (" + dpems::detail::num(mx.lo()) + ".." +
           dpems::detail::num(mx.hi()) +
           " rad/s). Hint: check the final drive, the wheel radius, the cycle's speed unit (m/s) "
           "and that the map's rows are speeds (its header row the torques)";
  return where + "it needs " + dpems::detail::num(t.motor_torque_Nm) + " N m at " +
         dpems::detail::num(wm) + " rad/s, and gives at most " + dpems::detail::num(limit) +
         " N m there (its map covers " + dpems::detail::num(mx.lo()) + ".." +
         dpems::detail::num(mx.hi()) +
         " rad/s). Hint: check the motor's torque limit and the vehicle's mass" + kmh_note(w);
}

/// The series hybrid's energy over the cycle: what the bus needs beyond the genset at its
/// maximum power, stage by stage (braking stages return what they recuperate), against the
/// charge the battery holds between the start SOC and the target's lower end (at the largest
/// open-circuit voltage of the grid's SOC range; the charge a target above the start needs, at
/// the smallest). "" when the battery can cover it; a need it
/// cannot cover leaves the target out of reach on any grid (losses only add to it).
inline std::string series_energy_shortfall(const SeriesHev& hev, const DriveCycle& cyc,
                                           const StudySettings& st) {
  double need_J = 0;
  for (const CycleStage& w : cyc.stages) {
    const SeriesHev::Traction t = hev.traction(w);
    if (!t.feasible) return "";  // (a stage cause is reported instead)
    need_J += (t.motor_power_W + hev.auxiliary_power_W - hev.genset.max_power_W()) * cyc.dt_s;
  }
  double vmax = 0, vmin = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= 10; ++i) {
    const double v = hev.battery.open_circuit_V(st.soc_lo + (st.soc_hi - st.soc_lo) * i / 10.0);
    vmax = std::max(vmax, v), vmin = std::min(vmin, v);
  }
  // (a target above the start needs charge: at least at the lowest voltage)
  const double charge_As = (st.soc0 - st.soc_final_lo) * hev.battery.capacity_As;
  const double have_J = charge_As * (charge_As > 0 ? vmax : vmin);
  if (!(need_J > have_J)) return "";
  return "over the cycle the electric bus needs " + dpems::detail::num(need_J / 3.6e6, 3) +
         " kWh more than the genset gives at its maximum power (" +
         dpems::detail::num(hev.genset.max_power_W(), 4) + " W), and the battery holds at most " +
         dpems::detail::num(std::max(have_J, 0.0) / 3.6e6, 3) +
         " kWh between the start SOC and the target's lower end: no control reaches the "
         "target on any grid. Hint: check auxiliary_power_W (in W, not kW), the genset's power "
         "and the battery's capacity";
}

/// A series study that found no optimum: its message gains the first stage the traction motor
/// cannot follow, if there is one.
inline void explain_series_failure(StudyResult& r, const SeriesHev& hev, const DriveCycle& cyc,
                                   const StudySettings& st, const StudyResult* a = nullptr) {
  if (explain_suboptimal(r, st, a)) return;
  strip_engine_hint(r);
  for (std::size_t k = 0; k < cyc.size(); ++k) {
    const std::string why = series_stage_infeasibility(hev, cyc, k, st.soc_lo, st.soc_hi);
    if (!why.empty()) {
      r.message += "; the first stage the vehicle cannot follow at any SOC: " + why;
      return;
    }
  }
  if (r.status == Status::target_unreachable)
    if (const std::string e = series_energy_shortfall(hev, cyc, st); !e.empty()) {
      r.message += "; " + e;
      return;
    }
  explain_grid_failure(r, st);
}

}  // namespace detail

/// Checks study A (series) without solving.
inline void check_series_a(const SeriesHev& hev, const DriveCycle& cyc, const StudySettings& st) {
  detail::check_series_inputs(hev, cyc, st);
  detail::preflight(detail::series_problem(SeriesSocModel{hev}, cyc, st), {st.soc0},
                    detail::options_a(st), "A");
}
/// Checks study C (series) without solving.
inline void check_series_c(const SeriesHev& hev, const DriveCycle& cyc, const StudySettings& st) {
  detail::check_series_inputs(hev, cyc, st);
  detail::preflight(detail::series_problem(SeriesSocTempModel{hev}, cyc, st), {st.soc0, st.temp0_C},
                    detail::options_c(st), "C");
}

/// Study A of a series hybrid: DP with state SOC, control the generator power. The `u` column
/// of the result is P_g in W.
inline StudyResult run_series_a(const SeriesHev& hev, const DriveCycle& cyc,
                                const StudySettings& st) {
  detail::check_series_inputs(hev, cyc, st);
  const auto t0 = std::chrono::steady_clock::now();
  StudyResult r;
  r.study = "A";
  const Options opt = detail::options_a(st);
  r.description = std::string("series hybrid, DP, state SOC, ") + to_string(opt.final_state);
  r.fuel_density_kg_per_l = st.fuel_density_kg_per_l;
  const auto p = detail::series_problem(SeriesSocModel{hev}, cyc, st);
  const auto s = solve(p, {st.soc0}, opt);
  detail::fill(r, s, cyc, false, false);
  detail::explain_series_failure(r, hev, cyc, st);
  r.soc_points = st.soc_points;
  r.control_points = p.controls.size();
  r.stages = p.stages();
  r.evaluations = p.states.size() * p.controls.size() * p.stages();
  r.wall_s = dpems::detail::seconds_since(t0);
  return r;
}

/// Study B of a series hybrid: the battery temperature along study A's controls.
inline StudyResult run_series_b(const SeriesHev& hev, const DriveCycle& cyc,
                                const StudySettings& st, const StudyResult& a) {
  const auto t0 = std::chrono::steady_clock::now();
  StudyResult r;
  r.study = "B";
  r.description = "series hybrid, temperature along A's optimum";
  r.fuel_density_kg_per_l = st.fuel_density_kg_per_l;
  if (a.controls.size() != cyc.size()) {
    r.status = a.status;
    r.message = "study A has no trajectory: " + a.message;
    return r;
  }
  auto p = detail::series_problem(SeriesSocTempModel{hev}, cyc, st);
  std::vector<Control<1>> u;
  for (const auto& c : a.controls) u.push_back({c[0]});
  const auto s = simulate(p, {st.soc0, st.temp0_C}, u);
  detail::fill(r, s, cyc, true, false);
  detail::explain_series_failure(r, hev, cyc, st, &a);
  r.soc_points = a.soc_points;
  r.control_points = a.control_points;
  r.stages = cyc.size();
  r.wall_s = dpems::detail::seconds_since(t0);
  return r;
}

/// Study C of a series hybrid: DP with states (SOC, theta).
inline StudyResult run_series_c(const SeriesHev& hev, const DriveCycle& cyc,
                                const StudySettings& st) {
  detail::check_series_inputs(hev, cyc, st);
  const auto t0 = std::chrono::steady_clock::now();
  StudyResult r;
  r.study = "C";
  const Options opt = detail::options_c(st);
  r.description =
      std::string("series hybrid, DP, states SOC and temperature, ") + to_string(opt.final_state);
  r.fuel_density_kg_per_l = st.fuel_density_kg_per_l;
  const auto p = detail::series_problem(SeriesSocTempModel{hev}, cyc, st);
  const auto s = solve(p, {st.soc0, st.temp0_C}, opt);
  detail::fill(r, s, cyc, true, false);
  detail::explain_series_failure(r, hev, cyc, st);
  r.soc_points = st.soc_points;
  r.temp_points = st.temp_points;
  r.control_points = p.controls.size();
  r.stages = p.stages();
  r.evaluations = p.states.size() * p.controls.size() * p.stages();
  r.wall_s = dpems::detail::seconds_since(t0);
  return r;
}

}  // namespace dpems::hev
