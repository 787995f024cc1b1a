#pragma once
/// \file hev/cycle.hpp
/// Drive cycles in per-stage form: speed, acceleration and (optionally) gear per stage.
///
/// Discretisation of a 1 Hz speed trace v(t_0..t_n) with step dt (the form the reference studies
/// and the established MATLAB DP tools use, see docs/hev.md): stage 0 holds v(t_0) with zero
/// acceleration (standing still for every standard cycle); for
/// stage k >= 1 the speed is the mean (v(t_{k-1}) + v(t_k)) / 2 and the acceleration the backward
/// difference (v(t_k) - v(t_{k-1})) / dt. A trace of n+1 samples gives n+1 stages.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

#include "dpems/error.hpp"
#include "dpems/hev/csv.hpp"

namespace dpems::hev {

/// Plausibility limits of a road vehicle's cycle: beyond them a number is a unit or sign error
/// (a 5.9e301 N m brake torque is not an optimum). Both loaders reject them.
inline constexpr double cycle_max_speed_mps = 150.0;  ///< 540 km/h
inline constexpr double cycle_max_accel_mps2 = 20.0;  ///< about 2 g
/// The longest time step a cycle may have (s): road cycles are sampled at 1 Hz or faster, and
/// a step of 1000 s is a trace in milliseconds read as seconds.
inline constexpr double cycle_max_step_s = 60.0;

namespace detail {
/// Refuses a column of a cycle table that the reader does not use: a `grade_pct` or
/// `temperature_C` column would otherwise look taken into account.
inline void check_cycle_columns(const CsvTable& t, std::initializer_list<std::string_view> known) {
  // no known column at all: another table (a map, a result) given as the cycle
  bool any = false;
  for (const auto& h : t.header)
    for (const auto k : known) any = any || h == k;
  if (!any) {
    std::string got;
    for (std::size_t i = 0; i < t.header.size() && i < 6; ++i)
      got += (i ? ", " : "") + shown(t.header[i]);
    if (t.header.size() > 6) got += ", ...";
    // a first line of numbers: no header (MATLAB's writematrix); names with units in them
    bool numbers = true, kmh = false, named = false;
    for (const auto& h : t.header) {
      char* end = nullptr;
      (void)std::strtod(h.c_str(), &end);
      numbers = numbers && !h.empty() && end == h.c_str() + h.size();
      std::string l = h;
      for (auto& ch : l) ch = static_cast<char>(ch >= 'A' && ch <= 'Z' ? ch - 'A' + 'a' : ch);
      kmh = kmh || l.find("km/h") != std::string::npos || l.find("kmh") != std::string::npos ||
            l.find("kph") != std::string::npos;
      named = named || l.rfind("time", 0) == 0 || l.rfind("speed", 0) == 0;
    }
    dpems::detail::fail_input(
        t.source,
        "a drive cycle: a speed trace (time_s, speed_mps) or a per-stage table (stage, "
        "speed_mps, accel_mps2, gear)",
        numbers ? "a first line of numbers (" + got + "): the file has no header line"
                : "a table with the columns " + got + " and none of those",
        numbers ? "add the header line time_s,speed_mps (a speed trace) or "
                  "stage,speed_mps,accel_mps2,gear (a per-stage table) above the data"
        : named ? std::string("name the columns time_s and speed_mps (time in s, speed in m/s") +
                      (kmh ? ": these speeds are in km/h, divide them by 3.6)" : ")") +
                      "; see docs/vehicle-files.md for the cycle's columns"
                : "is this the cycle? A map or a result table given as --cycle reads like this; "
                  "see docs/vehicle-files.md for the cycle's columns");
  }
  for (const auto& h : t.header) {
    bool ok = false;
    for (const auto k : known) ok = ok || h == k;
    if (ok) continue;
    std::string names;
    for (const auto k : known) names += (names.empty() ? "" : ", ") + std::string(k);
    std::string lower = h;
    for (auto& ch : lower) ch = static_cast<char>(ch >= 'A' && ch <= 'Z' ? ch - 'A' + 'a' : ch);
    const bool road =
        lower.find("grade") != std::string::npos || lower.find("slope") != std::string::npos ||
        lower.find("alt") != std::string::npos || lower.find("elev") != std::string::npos;
    const bool time = lower.rfind("time", 0) == 0 || lower == "t" || lower.rfind("t_", 0) == 0;
    const bool speed = lower.rfind("speed", 0) == 0 || lower == "v" || lower.rfind("v_", 0) == 0;
    // a speed trace with a gear column reads as a per-stage table whose time_s is unknown (a
    // trial was told to rename time_s to time_s)
    bool per_stage = false;
    for (const auto k : known) per_stage = per_stage || k == "accel_mps2";
    if (per_stage && h == "time_s")
      dpems::detail::fail_input(
          t.source,
          "a speed trace (time_s, speed_mps) or a per-stage table (stage, speed_mps, "
          "accel_mps2, gear)",
          "a speed trace with a gear column",
          "a speed trace cannot carry gears: for the file's gears write the per-stage table "
          "(one row per stage: stage, speed_mps, accel_mps2, gear; docs/vehicle-files.md), else "
          "remove the gear column (the shift rule, or --gear-control, then chooses the gears)");
    dpems::detail::fail_input(
        t.source, "only the columns " + names,
        "the column '" + shown(h) + "', which the cycle reader would ignore",
        road    ? "the vehicle models have no road grade: a flat road is all they drive; remove "
                  "the column to run the cycle flat"
        : time  ? "the time column is time_s, in seconds: rename it (and convert its unit: "
                  "milliseconds / 1000, minutes x 60)"
        : speed ? "the speed column is speed_mps, in m/s: rename it (and convert its unit: "
                  "km/h / 3.6, mph x 0.44704)"
                : "remove the column (unknown columns are refused, so that a misnamed one is "
                  "not silently ignored)");
  }
}
}  // namespace detail

/// One stage of a drive cycle (the exogenous input of the HEV models).
struct CycleStage {
  double speed_mps = 0.0;   ///< mean vehicle speed over the stage
  double accel_mps2 = 0.0;  ///< vehicle acceleration over the stage
  int gear = 1;             ///< engaged gear (1-based; 0 = clutch open)
};

/// What a per-stage table's `speed_mps` is. dpems's stages take the stage's mean speed (the mean
/// of its start and end speed, with `accel_mps2` its change over the stage), as its speed traces
/// and DPM's cycle files have it. Other tools export the speed at the stage's start with the
/// forward difference as acceleration (QSS style), or the speed at its end with the backward
/// difference: read so, `start` and `end` tables are converted to mean speeds
/// (v + a dt / 2, v - a dt / 2); read as mean speeds, they shift the energy demand (UDDS fuel
/// -8 % / +8 % on the reference HEV).
enum class StageSpeed {
  mean,   ///< the stage's mean speed (the default; speed traces are converted so)
  start,  ///< the speed at the stage's start, accel = (v_{k+1} - v_k) / dt
  end     ///< the speed at the stage's end, accel = (v_k - v_{k-1}) / dt
};

/// The option word of a convention ("mean", "start", "end").
inline const char* to_string(StageSpeed s) noexcept {
  return s == StageSpeed::start ? "start" : s == StageSpeed::end ? "end" : "mean";
}

/// A drive cycle in per-stage form.
struct DriveCycle {
  std::string name;                ///< for reports
  double dt_s = 1.0;               ///< stage duration
  std::vector<CycleStage> stages;  ///< one entry per DP stage
  bool has_gears = false;          ///< true when the gears came from the file or a shift rule
  /// What a reader found questionable but legitimate (e.g. a per-stage table whose speeds fit
  /// another `StageSpeed` convention better than the one it was read in): one sentence each,
  /// for the user to see. phev_study prints them with its other warnings.
  std::vector<std::string> warnings;

  /// Number of stages.
  std::size_t size() const noexcept { return stages.size(); }
  /// Distance covered, sum of speed x dt.
  double distance_m() const noexcept {
    double d = 0;
    for (const auto& s : stages) d += s.speed_mps * dt_s;
    return d;
  }
  /// Stages x dt (s).
  double duration_s() const noexcept { return static_cast<double>(stages.size()) * dt_s; }
  /// Highest stage speed (m/s).
  double max_speed_mps() const noexcept {
    double m = 0;
    for (const auto& s : stages) m = std::max(m, s.speed_mps);
    return m;
  }
  /// Mean speed over the stages with speed > 0 (m/s), 0 for a cycle that never moves.
  double mean_moving_speed_mps() const noexcept {
    double sum = 0;
    std::size_t n = 0;
    for (const auto& s : stages)
      if (s.speed_mps > 0) {
        sum += s.speed_mps;
        ++n;
      }
    return n ? sum / static_cast<double>(n) : 0.0;
  }
  /// Share of stages standing still.
  double stop_share() const noexcept {
    std::size_t n = 0;
    for (const auto& s : stages) n += s.speed_mps <= 0 ? 1 : 0;
    return stages.empty() ? 0.0 : static_cast<double>(n) / static_cast<double>(stages.size());
  }
};

/// Builds the per-stage cycle from a speed trace with constant time step (see the file comment).
inline DriveCycle from_speed_trace(const std::vector<double>& time_s,
                                   const std::vector<double>& speed_mps,
                                   const std::string& name = "cycle",
                                   const std::vector<std::size_t>& lines = {}) {
  // where sample i came from: the file line when known, else its index
  const auto at = [&](std::size_t i) {
    return i < lines.size() ? std::string(" at ") + name + ":" + std::to_string(lines[i])
                            : std::string(" at sample ") + std::to_string(i);
  };
  if (time_s.size() != speed_mps.size())
    dpems::detail::fail_input(
        name, "as many speeds as times",
        std::to_string(speed_mps.size()) + " speeds, " + std::to_string(time_s.size()) + " times",
        "pass matching columns");
  if (time_s.size() < 2)
    dpems::detail::fail_input(name, "a speed trace of at least 2 samples",
                              std::to_string(time_s.size()), "check the file");
  for (std::size_t i = 0; i < time_s.size(); ++i)
    if (!std::isfinite(time_s[i]))
      dpems::detail::fail_input(name, "finite times", "a non-finite value" + at(i),
                                "replace NaN/inf entries");
  // (sorted before the step is checked: two rows swapped are not an uneven step)
  for (std::size_t i = 1; i < time_s.size(); ++i)
    if (!(time_s[i] > time_s[i - 1]))
      dpems::detail::fail_input(
          name, "strictly increasing times",
          dpems::detail::num(time_s[i - 1]) + " then " + dpems::detail::num(time_s[i]) + at(i),
          "sort the trace and remove duplicate times");
  const double dt = time_s[1] - time_s[0];
  if (dt > cycle_max_step_s)
    dpems::detail::fail_input(
        name, "a time step of at most " + dpems::detail::num(cycle_max_step_s) + " s",
        dpems::detail::num(dt) + " s (" + dpems::detail::num(time_s[0]) + " then " +
            dpems::detail::num(time_s[1]) + at(1) + ")",
        "times are in s: if the file gives milliseconds, divide them by 1000");
  for (std::size_t i = 0; i < time_s.size(); ++i) {
    if (!std::isfinite(time_s[i]) || !std::isfinite(speed_mps[i]))
      dpems::detail::fail_input(name, "finite times and speeds", "a non-finite value" + at(i),
                                "replace NaN/inf entries");
    if (speed_mps[i] < 0)
      dpems::detail::fail_input(name, "speeds >= 0",
                                dpems::detail::num(speed_mps[i]) + " m/s" + at(i),
                                "dpems drives forward only; check the sign and the unit (m/s)");
    if (speed_mps[i] > cycle_max_speed_mps)
      dpems::detail::fail_input(name,
                                "speeds <= " + dpems::detail::num(cycle_max_speed_mps) + " m/s",
                                dpems::detail::num(speed_mps[i]) + " m/s" + at(i),
                                "check the unit: speeds are in m/s (km/h / 3.6)");
    if (i > 0) {
      const double d = time_s[i] - time_s[i - 1];
      if (std::abs(d - dt) > 1e-6 * std::max(1.0, dt))
        dpems::detail::fail_input(name, "a constant time step of " + dpems::detail::num(dt) + " s",
                                  "a step of " + dpems::detail::num(d) + " s" + at(i),
                                  "resample the trace to a constant step");
    }
  }
  for (std::size_t i = 1; i < time_s.size(); ++i) {
    const double a = (speed_mps[i] - speed_mps[i - 1]) / dt;
    if (!(std::abs(a) <= cycle_max_accel_mps2))
      dpems::detail::fail_input(
          name, "accelerations within +-" + dpems::detail::num(cycle_max_accel_mps2) + " m/s^2",
          dpems::detail::num(a) + " m/s^2 (speed " + dpems::detail::num(speed_mps[i - 1]) +
              " then " + dpems::detail::num(speed_mps[i]) + " m/s)" + at(i),
          "check the units (m/s, s) and the time step");
  }
  DriveCycle c;
  c.name = name;
  c.dt_s = dt;
  c.stages.resize(time_s.size());
  c.stages[0] = {speed_mps[0], 0.0, 1};
  for (std::size_t k = 1; k < time_s.size(); ++k)
    c.stages[k] = {0.5 * (speed_mps[k - 1] + speed_mps[k]), (speed_mps[k] - speed_mps[k - 1]) / dt,
                   1};
  return c;
}

/// Builds a cycle from a parsed speed trace with columns `time_s,speed_mps`.
inline DriveCycle speed_trace_from_table(const CsvTable& t) {
  const std::string& path = t.source;
  detail::check_cycle_columns(t, {"time_s", "speed_mps"});
  // (messages name the file as given; the cycle's name for reports is its file name)
  DriveCycle c = from_speed_trace(t.values("time_s"), t.values("speed_mps"), path, t.line);
  c.name = path.substr(path.find_last_of('/') + 1);
  return c;
}

/// Loads a speed trace with columns `time_s,speed_mps`.
inline DriveCycle load_speed_trace(const std::string& path) {
  return speed_trace_from_table(read_csv(path));
}

namespace detail {
/// Warns in `c.warnings` when a per-stage table's speeds fit another StageSpeed convention
/// clearly better than `given` (`misfit`: sum of (speed change - x dt)^2 over the sum of
/// squared speed changes, per convention; an exact table gives rounding, the others 0.03-0.3
/// on the shipped cycles). Returns the convention the table fits best.
inline StageSpeed check_stage_speeds(DriveCycle& c, const std::string& path, StageSpeed given,
                                     const std::array<double, 3>& misfit) {
  std::size_t best = 0;
  for (std::size_t f = 1; f < 3; ++f)
    if (misfit[f] < misfit[best]) best = f;
  const std::size_t g = static_cast<std::size_t>(given);
  if (best == g || !(misfit[g] > 2 * misfit[best] + 1e-3)) return given;
  const auto b = static_cast<StageSpeed>(best);
  const char* what[] = {"mean speeds (the mean of the stage's start and end speed)",
                        "start-of-stage speeds with forward-difference accelerations (QSS style)",
                        "end-of-stage speeds with backward-difference accelerations"};
  c.warnings.push_back(
      path + ": its speeds fit " + what[best] +
      " (its accelerations explain its speed changes to a misfit of " +
      dpems::detail::num(misfit[best], 2) + "), and it is read as " + what[g] + " (misfit " +
      dpems::detail::num(misfit[g], 2) +
      "). Read in the wrong convention, each stage's speed is off by half its speed change, "
      "which moves the fuel by several per cent (7 % on JN-1015). Hint: if the table is in that "
      "convention, read it with phev_study --stage-speeds " +
      to_string(b) + " (StageSpeed::" + to_string(b) + ")");
  return b;
}

/// Converts a per-stage table's `start` or `end` speeds to the stages' mean speeds
/// (v + a dt / 2, v - a dt / 2); a result below -0.05 m/s says the table is not in that
/// convention (`fits`: the one it fits best, for the hint).
inline void to_mean_speeds(DriveCycle& c, const std::string& path,
                           const std::vector<std::size_t>& lines, StageSpeed speeds,
                           StageSpeed fits) {
  if (speeds == StageSpeed::mean) return;
  const double sign = speeds == StageSpeed::start ? 0.5 : -0.5;
  for (std::size_t k = 0; k < c.size(); ++k) {
    CycleStage& s = c.stages[k];
    const double v = s.speed_mps + sign * s.accel_mps2 * c.dt_s;
    if (v < -0.05)
      dpems::detail::fail_input(
          path +
              (k < lines.size() ? ":" + std::to_string(lines[k]) : " stage " + std::to_string(k)),
          std::string("a mean speed >= 0 from the ") + to_string(speeds) + " speed " +
              dpems::detail::num(s.speed_mps) + " m/s and the acceleration " +
              dpems::detail::num(s.accel_mps2) + " m/s^2 (v " + (sign > 0 ? "+" : "-") +
              " a dt / 2)",
          dpems::detail::num(v) + " m/s",
          std::string("the table is not in the ") + to_string(speeds) + " convention" +
              (fits != speeds ? std::string(": its speeds fit '") + to_string(fits) +
                                    "' best (phev_study --stage-speeds " + to_string(fits) + ")"
                              : std::string(": check --stage-speeds (StageSpeed)")));
    s.speed_mps = std::max(v, 0.0);
  }
}
}  // namespace detail

/// Builds a cycle from a parsed per-stage table `stage,speed_mps,accel_mps2,gear` of stage
/// duration `dt_s`, whose speeds are in the convention `speeds` (converted to mean speeds). A
/// table that fits another convention clearly better gets a warning in `warnings`.
inline DriveCycle stage_table_from_table(const CsvTable& t, double dt_s = 1.0,
                                         StageSpeed speeds = StageSpeed::mean) {
  const std::string& path = t.source;
  detail::check_cycle_columns(t, {"stage", "speed_mps", "accel_mps2", "gear"});
  const std::size_t cs = t.column("stage"), cv = t.column("speed_mps"), ca = t.column("accel_mps2"),
                    cg = t.column("gear");
  DriveCycle c;
  c.name = path.substr(path.find_last_of('/') + 1);
  c.dt_s = dt_s;
  c.has_gears = true;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const auto& r = t.rows[i];
    const std::string where = path + ":" + std::to_string(t.line[i]);
    if (r[cs] != static_cast<double>(i))
      dpems::detail::fail_input(where,
                                "stage " + std::to_string(i) + " (stages numbered 0, 1, 2, ...)",
                                dpems::detail::num(r[cs]), "sort the rows by stage and fill gaps");
    if (r[cv] < 0)
      dpems::detail::fail_input(where, "a speed >= 0", dpems::detail::num(r[cv]),
                                "check the sign and unit");
    if (r[cv] > cycle_max_speed_mps)
      dpems::detail::fail_input(
          where, "a speed <= " + dpems::detail::num(cycle_max_speed_mps) + " m/s",
          dpems::detail::num(r[cv]), "check the unit: speeds are in m/s (km/h / 3.6)");
    if (!(std::abs(r[ca]) <= cycle_max_accel_mps2))
      dpems::detail::fail_input(
          where, "an acceleration within +-" + dpems::detail::num(cycle_max_accel_mps2) + " m/s^2",
          dpems::detail::num(r[ca]), "check the unit (m/s^2) and the sign");
    if (!(r[cg] >= 0 && r[cg] <= 99) || r[cg] != std::floor(r[cg]))
      dpems::detail::fail_input(where, "a whole gear number in 0..99", dpems::detail::num(r[cg]),
                                "gears are 1-based integers, 0 = clutch open");
    c.stages.push_back({r[cv], r[ca], static_cast<int>(r[cg])});
  }
  // the accelerations say how the speeds change: both sums agree within rounding and the
  // convention of the stage speeds (mean or end of the stage); all zeros, or km/h/s, do not
  double dv = 0, adt = 0;
  for (std::size_t k = 0; k < c.size(); ++k) {
    if (k > 0) dv += std::abs(c.stages[k].speed_mps - c.stages[k - 1].speed_mps);
    adt += std::abs(c.stages[k].accel_mps2) * dt_s;
  }
  if (dv > 1.0 && !(adt > dv / 3 && adt < 3 * dv))
    dpems::detail::fail_input(
        path + " accel_mps2",
        "accelerations that match the changes of the speeds (sum of |a| dt about the sum of "
        "|speed changes|, " +
            dpems::detail::num(dv) + " m/s, at a stage duration of " + dpems::detail::num(dt_s) +
            " s)",
        dpems::detail::num(adt) + " m/s",
        adt == 0 ? "fill the accel_mps2 column: (v_k - v_{k-1}) / dt"
                 : "check the column's unit (m/s^2) and the stage duration");
  // the stage duration the table implies: the speed changes fitted against the accelerations
  // (of the stage and the one before, as the mean-speed convention has them; or of either
  // alone), where the fit is close. A table exported at 2 s passed the check above (sums 2:1)
  // and ran as 1 s stages at half the distance and fuel.
  // The same fits at dt_s tell the convention of the speeds (StageSpeed): a trial's QSS-style
  // table (start speeds, forward differences) ran as mean speeds at -8 % fuel without a word.
  StageSpeed fits = speeds;  // the convention the speeds fit best, where that is clear
  if (dv > 1.0 && c.size() > 2) {
    double best_r = 0, best_dt = dt_s;
    std::array<double, 3> misfit{};  // sum (dv - x dt)^2 / sum dv^2, per StageSpeed
    for (int form = 0; form < 3; ++form) {
      double sxy = 0, sxx = 0, syy = 0;
      for (std::size_t k = 1; k < c.size(); ++k) {
        const double a1 = c.stages[k].accel_mps2, a0 = c.stages[k - 1].accel_mps2;
        // mean: the mean speeds change by the mean of two stages' accelerations; end: by the
        // stage's own; start: by the one before's
        const double x = form == 0 ? (a0 + a1) / 2 : form == 2 ? a1 : a0;
        const double y = c.stages[k].speed_mps - c.stages[k - 1].speed_mps;
        sxy += x * y, sxx += x * x, syy += y * y;
      }
      const double r = sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0;
      if (r > best_r) best_r = r, best_dt = sxy / sxx;
      misfit[static_cast<std::size_t>(form)] =
          syy > 0 ? (syy - 2 * dt_s * sxy + dt_s * dt_s * sxx) / syy : 0;
    }
    if (best_r > 0.9 && !(best_dt > 0.7 * dt_s && best_dt < 1.4 * dt_s))
      dpems::detail::fail_input(
          path + " accel_mps2",
          "stages of " + dpems::detail::num(dt_s) +
              " s (a per-stage table's stage duration; its speeds change by about its "
              "accelerations times that)",
          "speeds that change by " + dpems::detail::num(best_dt, 3) +
              " times the accelerations from stage to stage: a table of " +
              dpems::detail::num(best_dt, 2) + " s stages",
          "resample the table to " + dpems::detail::num(dt_s) +
              " s stages, or give the cycle as a speed trace (time_s, speed_mps), whose times "
              "set the step");
    fits = detail::check_stage_speeds(c, path, speeds, misfit);
  }
  detail::to_mean_speeds(c, path, t.line, speeds, fits);
  return c;
}

/// Loads a per-stage table with columns `stage,speed_mps,accel_mps2,gear` (stage duration dt_s,
/// speeds in the convention `speeds`).
inline DriveCycle load_stage_table(const std::string& path, double dt_s = 1.0,
                                   StageSpeed speeds = StageSpeed::mean) {
  return stage_table_from_table(read_csv(path), dt_s, speeds);
}

namespace detail {
/// A speed trace's stages have mean speeds by construction: another convention is refused.
inline void trace_speeds_are_mean(const std::string& path, StageSpeed speeds) {
  if (speeds != StageSpeed::mean)
    dpems::detail::fail_input(path,
                              std::string("a per-stage table (stage, speed_mps, accel_mps2, gear) "
                                          "for the stage-speed convention '") +
                                  to_string(speeds) + "'",
                              "a speed trace, whose stages take mean speeds by construction",
                              "leave out --stage-speeds (StageSpeed) for a trace");
}
}  // namespace detail

/// Either form from a parsed table, by the header: a per-stage table if it has a `gear`
/// column (its speeds in the convention `speeds`), else a speed trace.
inline DriveCycle cycle_from_table(const CsvTable& t, StageSpeed speeds = StageSpeed::mean) {
  for (const auto& h : t.header)
    if (h == "gear") return stage_table_from_table(t, 1.0, speeds);
  detail::trace_speeds_are_mean(t.source, speeds);
  return speed_trace_from_table(t);
}

/// Loads either form, by the header (see `cycle_from_table`).
inline DriveCycle load_cycle(const std::string& path, StageSpeed speeds = StageSpeed::mean) {
  return cycle_from_table(read_csv(path), speeds);
}

/// Speed-based shift rule with hysteresis. Upshift from gear g to g+1 when the speed reaches
/// `upshift_mps[g-1]`; downshift from g to g-1 when the speed falls below
/// `downshift_factor` x upshift_mps[g-2]. Standstill is gear 1. The defaults follow the JN-1015
/// gear schedule of the reference (1->2 at 18 km/h, 2->3 at 35 km/h, 3->4 at 50 km/h,
/// 4->5 at 68 km/h, 5->6 at 90 km/h).
struct ShiftRule {
  /// Upshift speed of gear g to g+1 at index g-1 (m/s). The default is the reference 6-speed's.
  std::vector<double> upshift_mps{5.0, 9.72, 13.9, 18.9, 25.0};
  /// Downshift below this share of the upshift speed.
  double downshift_factor = 0.8;
  /// Highest gear.
  int max_gear = 6;

  /// The engine speed at which a rule made by `from_ratios` shifts up: 300 rad/s (2865 rpm),
  /// about where the reference rule does (283-311 rad/s in the reference 6-speed).
  static constexpr double default_upshift_engine_rad_s = 300.0;
  /// A rule for any transmission: `ratios` are the total wheel-to-crankshaft ratios of gears
  /// 1, 2, ... (decreasing), and gear g shifts up when the engine turns at
  /// `upshift_engine_rad_s` in it: at v = upshift_engine_rad_s r_w / ratio_g.
  static ShiftRule from_ratios(const std::vector<double>& ratios, double wheel_radius_m,
                               double upshift_engine_rad_s = default_upshift_engine_rad_s) {
    ShiftRule s;
    s.max_gear = static_cast<int>(ratios.size());
    s.upshift_mps.clear();
    for (std::size_t g = 0; g + 1 < ratios.size(); ++g)
      s.upshift_mps.push_back(upshift_engine_rad_s * wheel_radius_m / ratios[g]);
    return s;
  }

  /// Gear for each stage of the cycle, following the speeds in order.
  std::vector<int> gears(const DriveCycle& c) const {
    if (max_gear < 1)
      dpems::detail::fail_input("ShiftRule", "at least one gear", std::to_string(max_gear), "");
    if (static_cast<int>(upshift_mps.size()) < max_gear - 1)
      dpems::detail::fail_input("ShiftRule", std::to_string(max_gear - 1) + " upshift speeds",
                                std::to_string(upshift_mps.size()), "one threshold per upshift");
    for (int g = 0; g + 1 < max_gear; ++g) {
      const double v = upshift_mps[static_cast<std::size_t>(g)];
      const double before = g > 0 ? upshift_mps[static_cast<std::size_t>(g - 1)] : 0.0;
      if (!(v > before) || !std::isfinite(v))
        dpems::detail::fail_input(
            "ShiftRule: upshift speed of gear " + std::to_string(g + 1),
            "speeds > 0 that increase from gear 1 up",
            dpems::detail::num(v) + " m/s after " + dpems::detail::num(before) + " m/s",
            "a rule made from the gear ratios needs ratios that decrease from gear 1 up");
    }
    if (!(downshift_factor > 0 && downshift_factor <= 1))
      dpems::detail::fail_input("ShiftRule: downshift_factor", "a share in (0, 1]",
                                dpems::detail::num(downshift_factor), "");
    std::vector<int> g(c.size(), 1);
    int cur = 1;
    for (std::size_t k = 0; k < c.size(); ++k) {
      const double v = c.stages[k].speed_mps;
      while (cur < max_gear && v >= upshift_mps[static_cast<std::size_t>(cur - 1)]) ++cur;
      while (cur > 1 && v < downshift_factor * upshift_mps[static_cast<std::size_t>(cur - 2)])
        --cur;
      if (v <= 0) cur = 1;
      g[k] = cur;
    }
    return g;
  }
  /// Writes the rule's gears into the cycle.
  void apply(DriveCycle& c) const {
    const auto g = gears(c);
    for (std::size_t k = 0; k < c.size(); ++k) c.stages[k].gear = g[k];
    c.has_gears = true;
  }
};

}  // namespace dpems::hev
