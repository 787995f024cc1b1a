#pragma once
// The study pipeline of phev_study for one vehicle and one cycle, shared by a study run
// (main.cpp) and each case of a sweep (sweep.hpp): the vehicle file's settings applied, the
// cycle loaded, every study's settings checked before the first solve, the studies solved.

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <dpems/dpems.hpp>
#include <dpems/hev/mat.hpp>
#include <dpems/hev/series_hev.hpp>
#include <dpems/hev/vehicle_file.hpp>

#include "args.hpp"
#include "studies.hpp"

namespace phev {

/// The --vehicle file's settings replace the built-in ones; its architecture decides which
/// studies exist (a series hybrid and a parallel file without a temperature-dependent pack have
/// no study C-coupled).
inline void apply_vehicle(Args& a, const dpems::hev::VehicleFile& vf) {
  const bool coupled = !vf.is_series() && vf.temperature_dependent_pack.has_value();
  if (!coupled) {
    if (a.battery_given && a.battery != "reference")
      throw dpems::InvalidInput(
          "phev_study: --battery: expected reference for " + vf.path + ", got '" + a.battery +
          "'. Hint: the vehicle file has no battery_temperature_dependent pack" +
          (vf.is_series() ? " (series hybrids have none)" : "") + "; see docs/vehicle-files.md");
    a.battery = "reference";
  } else {
    a.st.coupled_pack =
        std::make_shared<const dpems::hev::BatteryElectricByTemp>(*vf.temperature_dependent_pack);
  }
  if (vf.is_series() && a.st.gear_control)
    throw dpems::InvalidInput(
        "phev_study: --gear-control: expected a vehicle with gears, got the "
        "series hybrid " +
        vf.path + ". Hint: a series hybrid has a single final-drive ratio");
}

inline bool ends_with(const std::string& s, const std::string& e) {
  return s.size() >= e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0;
}

/// The --cycle file: a .mat file with the --mat-* names, or a CSV table.
inline dpems::hev::DriveCycle load_study_cycle(const Args& a) {
  if (ends_with(a.cycle, ".mat") || ends_with(a.cycle, ".MAT")) {
    dpems::hev::MatCycleNames names{a.mat_time, a.mat_speed, a.mat_accel,
                                    a.mat_gear, a.mat_dt_s,  a.stage_speeds};
    return dpems::hev::load_mat_cycle(a.cycle, names);
  }
  if (!a.mat_time.empty() || !a.mat_speed.empty() || !a.mat_accel.empty() || !a.mat_gear.empty() ||
      a.mat_dt_s > 0)
    throw dpems::InvalidInput("phev_study: --mat-*: expected a .mat --cycle, got '" + a.cycle +
                              "'. Hint: the --mat-* options name variables of MATLAB files");
  return dpems::hev::load_cycle(a.cycle, a.stage_speeds);
}

/// Appends the printf-formatted text to `out` (the warnings of prepare_studies).
[[gnu::format(printf, 2, 3)]] inline void warnf(std::vector<std::string>& out, const char* f, ...) {
  std::va_list ap, ap2;
  va_start(ap, f);
  va_copy(ap2, ap);
  const int n = std::vsnprintf(nullptr, 0, f, ap);
  std::string s(n > 0 ? static_cast<std::size_t>(n) : 0, '\0');
  if (n > 0) std::vsnprintf(s.data(), s.size() + 1, f, ap2);
  va_end(ap2);
  va_end(ap);
  out.push_back(std::move(s));
}

/// A final-state target narrower than one grid cell is widened to the cell around its centre
/// (docs/theory.md, "Targets"): says so, with the band the DP solves for and the grid size
/// that resolves the target as given.
inline void warn_narrow_target(std::vector<std::string>& out, const char* what, const char* option,
                               double lo, double hi, std::size_t points, double target_lo,
                               double target_hi) {
  if (points < 2 || !(hi > lo)) return;  // refused by the settings' checks
  const dpems::Grid<1> g(dpems::Axis::uniform(lo, hi, points));
  const dpems::Box<1> band = dpems::detail::target_band(dpems::Box<1>{{target_lo}, {target_hi}}, g);
  const double width = std::min(target_hi, hi) - std::max(target_lo, lo);
  if (!(band.hi[0] - band.lo[0] > width)) return;
  std::string hint = "a point target is met to within half a cell: more " + std::string(option) +
                     " narrow the band";
  if (width > 0)
    hint = "use " + std::string(option) + " " +
           std::to_string(dpems::hev::detail::points_for_cells(lo, hi, target_lo, target_hi, 1)) +
           " or more for the target as given";
  warnf(out,
        "the final %s target [%s, %s] is narrower than one grid cell "
        "(%s): the DP solves for [%s, %s], and the trajectory may end anywhere in it. "
        "Hint: %s",
        what, dpems::detail::num(target_lo).c_str(), dpems::detail::num(target_hi).c_str(),
        dpems::detail::num((hi - lo) / static_cast<double>(points - 1)).c_str(),
        dpems::detail::num(band.lo[0]).c_str(), dpems::detail::num(band.hi[0]).c_str(),
        hint.c_str());
}

/// Gears of the cycle (the shift rule when it has none and the DP does not pick them) and every
/// requested study checked without solving; throws InvalidInput. `warnings`: where the warnings
/// about questionable inputs go (one text each, without the program's prefix), or nullptr.
inline void prepare_studies(const Args& a, const dpems::hev::VehicleFile* vf,
                            const dpems::hev::ParallelHev& hev, dpems::hev::DriveCycle& cyc,
                            std::vector<std::string>* warnings) {
  const bool series = vf && vf->is_series();
  if (series) {
    // the series hybrid has no gearbox: the cycle's gears are not used
    if (a.want_a()) dpems::hev::check_series_a(vf->series, cyc, a.st);
    if (a.want_c()) dpems::hev::check_series_c(vf->series, cyc, a.st);
  }
  // the vehicle file's shift rule (its own, or made from its ratios); the built-in reference
  // vehicle's is the default
  if (!series && !cyc.has_gears && !a.st.gear_control)
    (vf ? vf->shift_rule : dpems::hev::ShiftRule{}).apply(cyc);
  auto settings_c = [&](bool coupled) {
    auto st = a.st;
    st.coupled_battery = coupled;
    return st;
  };
  if (!series && a.want_a()) dpems::hev::check_study_a(hev, cyc, a.st);
  if (!series && a.want_c_reference()) dpems::hev::check_study_c(hev, cyc, settings_c(false));
  if (!series && a.want_c_coupled()) dpems::hev::check_study_c(hev, cyc, settings_c(true));
  if (!warnings) return;
  std::vector<std::string>& out = *warnings;
  out.insert(out.end(), cyc.warnings.begin(), cyc.warnings.end());  // the cycle reader's
  // (the shift rule is applied only without --gear-control: here the gears are the file's)
  if (!series && a.st.gear_control && cyc.has_gears)
    warnf(out,
          "--gear-control: the DP chooses the gears, and the cycle's "
          "gear column is not used. Hint: leave out --gear-control to drive the cycle's "
          "gears");
  warn_narrow_target(out, "SOC", "--soc-points", a.st.soc_lo, a.st.soc_hi, a.st.soc_points,
                     a.st.soc_final_lo, a.st.soc_final_hi);
  if (a.want_c())
    warn_narrow_target(out, "temperature", "--temp-points", a.st.temp_lo_C, a.st.temp_hi_C,
                       a.st.temp_points, a.st.temp_final_lo_C, a.st.temp_final_hi_C);
  // a temperature-dependent pack whose table does not cover the study's temperatures: clamped
  // there, silently (a trial's table from 25 degC under a start at 15: -0.7 % fuel)
  if (a.want_c_coupled() && a.st.coupled_pack) {
    const dpems::Axis& ta = a.st.coupled_pack->open_circuit_V.x_axis();
    const double lo = std::min(a.st.temp_lo_C, a.st.temp0_C),
                 hi = std::max(a.st.temp_hi_C, a.st.temp0_C);
    if (lo < ta.lo() - 1e-9 || hi > ta.hi() + 1e-9)
      warnf(out,
            "the temperature-dependent pack's cell table covers %s "
            "to %s degC, the study's temperatures (grid and start) %s to %s degC: outside "
            "the table its first or last temperature's values are used (clamped). Hint: "
            "give the cell table rows down to %s and up to %s degC, or narrow the "
            "temperature grid (/grids/temperature_C of the vehicle file)",
            dpems::detail::num(ta.lo()).c_str(), dpems::detail::num(ta.hi()).c_str(),
            dpems::detail::num(lo).c_str(), dpems::detail::num(hi).c_str(),
            dpems::detail::num(lo).c_str(), dpems::detail::num(hi).c_str());
  }
  double top = 0;  // a cycle in km/h read as m/s
  std::size_t top_k = 0;
  for (std::size_t k = 0; k < cyc.size(); ++k)
    if (cyc.stages[k].speed_mps > top) top = cyc.stages[k].speed_mps, top_k = k;
  double peak_a = 0;  // km/h read as m/s also makes the accelerations 3.6 times as steep
  for (const auto& w : cyc.stages) peak_a = std::max(peak_a, std::abs(w.accel_mps2));
  if (top > 200 / 3.6 || (top > 140 / 3.6 && peak_a > 3.0))
    warnf(out,
          "the cycle's top speed is %s m/s (%s km/h, stage %zu)%s; "
          "a cycle's speeds are in m/s. Hint: if the file gives km/h, divide the speeds "
          "by 3.6 (mph: multiply them by 0.44704)",
          dpems::detail::num(top).c_str(), dpems::detail::num(top * 3.6).c_str(), top_k,
          top > 200 / 3.6
              ? ""
              : (", with accelerations up to " + dpems::detail::num(peak_a, 3) + " m/s^2").c_str());
  // a fast logger's trace with its times in ms: steps of 10-50 "s" (100-20 Hz) between which
  // the speed hardly changes (a real trace with 10 s steps changes by m/s in them)
  if (cyc.dt_s >= 5 && top > 1 && peak_a < 0.1)
    warnf(out,
          "the cycle's time step is %s s, over %zu stages (%s h), "
          "with accelerations of at most %s m/s^2: a trace logged at %s Hz with its times "
          "in milliseconds reads like this. Hint: if the times are in ms, divide them by "
          "1000",
          dpems::detail::num(cyc.dt_s).c_str(), cyc.size(),
          dpems::detail::num(cyc.duration_s() / 3600, 3).c_str(),
          dpems::detail::num(peak_a, 2).c_str(), dpems::detail::num(1000 / cyc.dt_s, 3).c_str());
  if (!series && !a.st.gear_control) {
    const dpems::hev::detail::OverSpeed o = dpems::hev::detail::engine_over_speed(cyc, hev);
    if (o.stages > 0)
      warnf(out,
            "in %zu stages of the cycle the gear turns the engine "
            "above its map's highest speed, %s rad/s (up to %s rad/s at stage %zu, gear "
            "%d); the engine gives no torque there (the map's last speed is its maximum). "
            "Hint: if the engine runs faster, add map rows up to its maximum speed; else "
            "check the gears (or the shift rule), the ratios and the cycle's speed unit "
            "(m/s)",
            o.stages, dpems::detail::num(hev.engine.max_speed_rad_s()).c_str(),
            dpems::detail::num(o.w_rad_s).c_str(), o.stage, o.gear);
  }
  // (the reference map starts at 112 rad/s, 12 % above its idle speed: a short extrapolation)
  if (!series && hev.engine.idle_speed_rad_s < 0.8 * hev.engine.efficiency.x_min())
    warnf(out,
          "the engine map starts at %s rad/s, above the idle speed "
          "%s rad/s: between them the engine's efficiency and full-load torque are "
          "extrapolated from the map's first segment (efficiency %s at idle). Hint: add "
          "map rows down to the idle speed",
          dpems::detail::num(hev.engine.efficiency.x_min()).c_str(),
          dpems::detail::num(hev.engine.idle_speed_rad_s).c_str(),
          dpems::detail::num(hev.engine.efficiency(hev.engine.idle_speed_rad_s), 3).c_str());
  {
    // a torque limit that stops short of the efficiency map is extended from its last segment
    // (a flat 250 N m to 1100 rad/s turns a 90 kW motor into a 275 kW one)
    const dpems::hev::Motor& m = series ? vf->series.motor : hev.motor;
    const double wl = m.max_torque_Nm.x_max(), wm = m.efficiency.x_axis().hi();
    if (wl < 0.9 * wm)
      warnf(out,
            "the %smotor's torque limit ends at %s rad/s, below its "
            "efficiency map's highest speed, %s rad/s: above it the limit is extended "
            "from its last segment (at %s rad/s: %s N m, %s kW). Hint: give the torque "
            "limit up to the map's highest speed",
            series ? "traction " : "", dpems::detail::num(wl).c_str(),
            dpems::detail::num(wm).c_str(), dpems::detail::num(wm).c_str(),
            dpems::detail::num(m.max_torque_Nm(wm), 4).c_str(),
            dpems::detail::num(m.max_torque_Nm(wm) * wm / 1e3, 4).c_str());
    // and the other way round: a map short of the limit's speeds, or far beyond its torques,
    // is what a transposed map looks like where the two ranges are alike (a re-trial's maps
    // passed the transposition check at +4 to +29 % fuel)
    double tl = 0;
    for (const double v : m.max_torque_Nm.values()) tl = std::max(tl, v);
    const double tm = m.efficiency.y_axis().hi();
    if (wm < 0.9 * wl || tm > 1.5 * tl) {
      const std::string what = wm < 0.9 * wl ? "above " + dpems::detail::num(wm) +
                                                   " rad/s the motor cannot run (outside its map)"
                                             : std::string("most of the map lies beyond the limit");
      warnf(out,
            "the %smotor's efficiency map covers speeds up to %s "
            "rad/s and torques up to %s N m, its torque limit speeds up to %s rad/s and "
            "torques up to %s N m: %s. Hint: if the map is transposed (torques down the "
            "first column, speeds in the header row), write one row per speed; otherwise "
            "give the map over the limit's speeds",
            series ? "traction " : "", dpems::detail::num(wm).c_str(),
            dpems::detail::num(tm).c_str(), dpems::detail::num(wl).c_str(),
            dpems::detail::num(tl).c_str(), what.c_str());
    }
    // a map that stops below the limit's torques derates the motor to the map (a trial's map
    // to 100 N m under a 250 N m limit ran optimal at +2.2 % fuel without a word)
    if (tm < 0.95 * tl && !(wm < 0.9 * wl || tm > 1.5 * tl))
      warnf(out,
            "the %smotor's efficiency map covers torques up to %s N m, "
            "its torque limit reaches %s N m: the motor gives at most %s N m (beyond the "
            "map's torques it has no efficiency). Hint: give the map up to the limit's "
            "torques, or lower the limit to the map",
            series ? "traction " : "", dpems::detail::num(tm).c_str(),
            dpems::detail::num(tl).c_str(), dpems::detail::num(tm).c_str());
  }
  // a torque curve's single row far above (or below) both neighbours: a typo (137 -> 1370 in
  // one row of a trial's full-load curve passed every check at -1.0 % fuel)
  // (and an efficiency: 0.04 for 0.40 in one row of a trial's engine map, +5 % fuel)
  const auto spikes = [&out](const dpems::hev::Table1D& t, const char* what, const char* unit,
                             const char* curve) {
    const auto& v = t.values();
    const auto& w = t.axis().points();
    for (std::size_t i = 1; i + 1 < v.size(); ++i) {
      const double hi = std::max(v[i - 1], v[i + 1]), lo = std::min(v[i - 1], v[i + 1]);
      if (!(v[i] > 3.0 * hi && hi > 0) && !(v[i] < lo / 3.0 && lo > 0)) continue;
      warnf(out,
            "the %s is %s%s at %s rad/s, %s its neighbours' (%s%s "
            "at %s rad/s, %s%s at %s rad/s): %s does not jump so. Hint: "
            "check that row for a typo (a digit too many or too few)",
            what, dpems::detail::num(v[i]).c_str(), unit, dpems::detail::num(w[i]).c_str(),
            v[i] > hi ? "over 3 times" : "under a third of", dpems::detail::num(v[i - 1]).c_str(),
            unit, dpems::detail::num(w[i - 1]).c_str(), dpems::detail::num(v[i + 1]).c_str(), unit,
            dpems::detail::num(w[i + 1]).c_str(), curve);
    }
  };
  if (series) {
    spikes(vf->series.motor.max_torque_Nm, "traction motor's torque limit", " N m",
           "a full-load curve");
  } else {
    spikes(hev.engine.max_torque_Nm, "engine's full-load torque", " N m", "a full-load curve");
    spikes(hev.motor.max_torque_Nm, "motor's torque limit", " N m", "a full-load curve");
    spikes(hev.engine.efficiency, "engine's efficiency eta_internal", "", "an efficiency curve");
  }
  const double bound =
      series ? vf->series.genset.fuel_kg_s(vf->series.genset.max_power_W()) * cyc.duration_s()
             : dpems::hev::fuel_cost_bound_kg(hev, cyc);
  if (a.st.options.infeasible_cost > 0 && a.st.options.infeasible_cost < bound)
    warnf(out,
          "--infeasible-cost %s is below the cycle's plausible fuel "
          "cost (up to %s kg: the engine's full-load fuel rate over %s s); infeasible arcs "
          "can then look cheaper than feasible ones and the targets unreachable. Hint: use "
          "a value far above it, or leave it automatic (0, the default)",
          dpems::detail::num(a.st.options.infeasible_cost).c_str(),
          dpems::detail::num(bound).c_str(), dpems::detail::num(cyc.duration_s()).c_str());
}

/// Solves the requested studies with settings `st` (a.st with cancel/progress/threads of the
/// caller). `begin(study)` is called before each DP solve, `after()` after each study (e.g. to
/// stop on a signal).
inline std::vector<dpems::hev::StudyResult> run_studies(
    const Args& a, const dpems::hev::VehicleFile* vf, const dpems::hev::ParallelHev& hev,
    const dpems::hev::DriveCycle& cyc, const dpems::hev::StudySettings& st,
    const std::function<void(const std::string&)>& begin, const std::function<void()>& after) {
  std::vector<dpems::hev::StudyResult> rs;
  if (vf && vf->is_series()) {
    const dpems::hev::SeriesHev& sh = vf->series;
    if (a.want_a()) {
      begin("A");
      rs.push_back(dpems::hev::run_series_a(sh, cyc, st));
      after();
    }
    if (a.want_b()) {
      rs.push_back(dpems::hev::run_series_b(sh, cyc, st, rs[0]));
      after();
    }
    if (a.want_c()) {
      begin("C");
      rs.push_back(dpems::hev::run_series_c(sh, cyc, st));
      after();
    }
    return rs;
  }
  if (a.want_a()) {
    begin("A");
    rs.push_back(dpems::hev::run_study_a(hev, cyc, st));
    after();
  }
  if (a.want_b()) {
    rs.push_back(dpems::hev::run_study_b(hev, cyc, st, rs[0]));
    after();
  }
  for (const bool coupled : {false, true}) {
    if (!(coupled ? a.want_c_coupled() : a.want_c_reference())) continue;
    begin(coupled ? "C-coupled" : "C");
    auto sc = st;
    sc.coupled_battery = coupled;
    rs.push_back(dpems::hev::run_study_c(hev, cyc, sc));
    after();
  }
  return rs;
}

}  // namespace phev
