#pragma once
// Command line of phev_study, parsed with CLI11. Every value is taken as text and converted
// here, so that each bad argument gets the house message "phev_study: --opt: expected ..., got
// '...'. Hint: see phev_study --help". parse_args never exits and never prints: it returns the
// arguments, or `help` set, or throws dpems::InvalidInput (tests/fuzz/fuzz_args.cpp relies on
// that).

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <dpems/error.hpp>
#include <dpems/hev/csv.hpp>
#include <dpems/hev/vehicle_file.hpp>

#include "studies.hpp"

#ifndef DPEMS_DATA_DIR
#define DPEMS_DATA_DIR "data"
#endif

namespace phev {

struct Args {
  std::string study = "all";
  std::string cycle;
  bool cycle_given = false;  ///< --cycle was on the command line (else the default JN-1015)
  std::string data_dir = DPEMS_DATA_DIR;
  std::string out = "results";
  std::string battery = "both";
  bool battery_given = false;  ///< --battery was on the command line
  std::string vehicle;         ///< --vehicle FILE ("" = the built-in reference vehicle)
  /// --mat-time/--mat-speed/--mat-accel/--mat-gear/--mat-dt: variables of a .mat cycle
  std::string mat_time, mat_speed, mat_accel, mat_gear;
  double mat_dt_s = 0.0;
  /// --stage-speeds: what a per-stage cycle table's speeds are
  dpems::hev::StageSpeed stage_speeds = dpems::hev::StageSpeed::mean;
  bool json = false, plots = true, force = false, quiet = false;
  bool help = false;  ///< --help was given: print `usage` and stop
  dpems::hev::StudySettings st;

  bool want_a() const { return study == "all" || study == "A" || study == "B"; }
  bool want_b() const { return study == "all" || study == "B"; }
  bool want_c() const { return study == "all" || study == "C"; }
  bool want_c_reference() const { return want_c() && battery != "temp-dependent"; }
  bool want_c_coupled() const { return want_c() && battery != "reference"; }
};

inline const char* usage =
    "usage: phev_study [options]\n"
    "Runs the studies of the reference parallel HEV (Mousaei, 'Improving Energy Management of\n"
    "Hybrid Electric Vehicles by Considering Battery Electric-Thermal Model'):\n"
    "  A  DP with state SOC            B  battery temperature along A's optimum\n"
    "  C  DP with states SOC and battery temperature\n"
    "\n"
    "options (the defaults shown are the reference vehicle's; a --vehicle file's grids and\n"
    "targets replace them):\n"
    "  --study A|B|C|all        which studies (B needs A and runs it; default all)\n"
    "  --vehicle FILE           vehicle description (JSON, docs/vehicle-files.md): a parallel\n"
    "                           or a series hybrid with its maps, grids and targets; the\n"
    "                           grid and target options below override the file's values\n"
    "                           (default: the built-in reference parallel HEV)\n"
    "  --cycle FILE             drive cycle: per-stage table with gears, or a time_s,speed_mps\n"
    "                           trace (gears from the speed-based shift rule unless\n"
    "                           --gear-control), or a MATLAB .mat file (DPM's speed_vector,\n"
    "                           acceleration_vector, gearnumber_vector, or a time/speed\n"
    "                           trace); default data/cycles/jn1015_with_gears.csv (the\n"
    "                           reference 6-speed's gears; a --vehicle with other gear\n"
    "                           ratios: jn1015.csv in the gears of its shift rule)\n"
    "  --mat-speed NAME, --mat-accel NAME, --mat-gear NAME, --mat-time NAME\n"
    "                           variables of a .mat cycle (default: recognised by name)\n"
    "  --mat-dt S               stage duration of a per-stage .mat cycle (default: its dt_s or\n"
    "                           Ts variable, else 1 s)\n"
    "  --stage-speeds mean|start|end\n"
    "                           what a per-stage cycle's speed_mps is: the stage's mean speed\n"
    "                           (default; DPM's files), its start speed with forward-difference\n"
    "                           accelerations (QSS style) or its end speed with backward\n"
    "                           differences; start and end are converted to mean speeds\n"
    "  --soc-points N           SOC grid points over [0.4, 0.7] (61)\n"
    "  --temp-points N          temperature grid points over [10, 30] C (41)\n"
    "  --control-points N       torque-split points over [-1, 1] (21)\n"
    "  --soc0 X                 initial SOC (0.55)\n"
    "  --temp0 X                initial battery temperature in C (20)\n"
    "  --soc-final LO,HI        final SOC target (0.55,0.56)\n"
    "  --temp-final LO,HI       final temperature target in C (15,25)\n"
    "  --final-state auto|level-set|boundary-line|penalty\n"
    "                           final-state method; auto: boundary line for A (one state),\n"
    "                           level set for C (two states; boundary-line is for one state)\n"
    "  --infeasible-cost X      penalty method: cost of unreachable points, DPM's MyInf\n"
    "                           (0 = automatic: twice a bound of any path's cost; default)\n"
    "  --forward auto|policy|value       forward simulation (auto: value if it fits)\n"
    "  --threads N              threads of the backward pass (0 = all cores, at most 1024)\n"
    "  --kernel auto|avx512|avx2|portable   inner loop of the backward pass (auto: the best\n"
    "                           this CPU and problem allow; a choice that cannot run is an error)\n"
    "  --gear-control           let the DP pick the gear (a second, discrete control)\n"
    "  --battery reference|temp-dependent|both   pack electrics of study C (both)\n"
    "  --data-dir DIR           folder with cycles/ and parallel_hev/ (the repository's data/)\n"
    "  --out DIR                output folder (default: results, in the working folder)\n"
    "  --force                  overwrite files in --out that phev_study did not create\n"
    "                           (never one of the run's input files)\n"
    "  --no-plots               do not run gnuplot\n"
    "  --json                   print summary.json to stdout (the table then goes to stderr)\n"
    "  --quiet                  no table, no progress\n"
    "  --help                   this text\n"
    "\n"
    "sweeps: phev_study sweep SWEEP.json --out DIR [--shard I/N] [--merge] runs the studies on\n"
    "every case of a sweep file (docs/sweeps.md; phev_study sweep --help)\n"
    "\n"
    "outputs in --out: study_<X>.csv trajectories, summary.json, plots (PNG and SVG) when\n"
    "gnuplot is installed. A run replaces the whole result set of the previous run or, when it\n"
    "fails or is interrupted, leaves it as it was; other files in --out are never touched.\n"
    "Each option is given at most once (twice with different values is an error).\n"
    "exit status: 0 done, 2 bad input or output folder, 3 a study without optimum, 4 plotting\n"
    "failed (results complete), 130/143/129 interrupted by SIGINT/SIGTERM/SIGHUP.\n";

namespace detail {

[[noreturn]] inline void bad_arg(const std::string& opt, const std::string& expected,
                                 const std::string& got, const std::string& hint = "") {
  throw dpems::InvalidInput(
      "phev_study: " + opt + ": expected " + expected + ", got '" + dpems::hev::detail::shown(got) +
      "'. Hint: " + (hint.empty() ? "" : hint + "; ") + "see phev_study --help");
}

inline double to_double(const std::string& opt, const std::string& s) {
  if (!dpems::hev::detail::plain_decimal(s)) bad_arg(opt, "a number", s);
  const double v = std::strtod(s.c_str(), nullptr);
  if (!std::isfinite(v)) bad_arg(opt, "a finite number", s);
  return v;
}

inline std::size_t to_count(const std::string& opt, const std::string& s, std::size_t min,
                            std::size_t max) {
  bool digits = !s.empty() && s.size() <= 19;
  for (char c : s) digits = digits && c >= '0' && c <= '9';
  const std::string range = std::to_string(min) + " to " + std::to_string(max);
  if (!digits) {
    bool all = !s.empty();
    for (char c : s) all = all && c >= '0' && c <= '9';
    if (all) bad_arg(opt, "a whole number from " + range, s);  // more than 19 digits
    bad_arg(opt, "a whole number >= " + std::to_string(min), s);
  }
  const unsigned long long v = std::strtoull(s.c_str(), nullptr, 10);
  if (v < min) bad_arg(opt, "a whole number >= " + std::to_string(min), s);
  if (v > max) bad_arg(opt, "a whole number from " + range, s);
  return static_cast<std::size_t>(v);
}

inline std::pair<double, double> to_range(const std::string& opt, const std::string& s) {
  const auto comma = s.find(',');
  if (comma == std::string::npos) bad_arg(opt, "LO,HI", s);
  const double lo = to_double(opt, s.substr(0, comma)), hi = to_double(opt, s.substr(comma + 1));
  if (lo > hi) bad_arg(opt, "LO <= HI", s);
  return {lo, hi};
}

inline void check_path(const std::string& opt, const std::string& v, const char* what) {
  if (v.empty()) bad_arg(opt, what, v, "an empty path does not mean the default; omit the option");
  if (v[0] == '-')
    bad_arg(opt, what, v,
            "the value looks like an option (did you forget the value?); write ./" + v +
                " for a path that starts with '-'");
  if (v.find('\0') != std::string::npos) bad_arg(opt, what + std::string(" without NUL"), v);
}

}  // namespace detail

/// Parses the arguments after the program name.
/// With `base` (the settings of the --vehicle file), grids, initial state and targets start
/// from it; without it and with --vehicle given, the settings are not validated (main() parses
/// again with the file's settings).
inline Args parse_args(const std::vector<std::string>& args,
                       const dpems::hev::VehicleSettings* base = nullptr) {
  using namespace detail;
  Args a;
  a.st.options.threads = 0;
  if (base) {
    a.st.soc_points = base->soc_points;
    a.st.temp_points = base->temp_points;
    a.st.control_points = base->control_points;
    a.st.soc_lo = base->soc_lo;
    a.st.soc_hi = base->soc_hi;
    a.st.temp_lo_C = base->temp_lo_C;
    a.st.temp_hi_C = base->temp_hi_C;
    a.st.soc0 = base->soc0;
    a.st.temp0_C = base->temp0_C;
    a.st.soc_final_lo = base->soc_final_lo;
    a.st.soc_final_hi = base->soc_final_hi;
    a.st.temp_final_lo_C = base->temp_final_lo_C;
    a.st.temp_final_hi_C = base->temp_final_hi_C;
    a.st.fuel_density_kg_per_l = base->fuel_density_kg_per_l;
  }

  CLI::App app{"phev_study"};
  app.set_help_flag();  // our own --help with the usage text above
  app.allow_extras();   // unknown arguments are reported below in the house style
  std::string study, cycle, soc_points, temp_points, control_points, soc0, temp0, soc_final,
      temp_final, final_state, infeasible, forward, threads, kernel, battery, data_dir, out,
      vehicle, mat_time, mat_speed, mat_accel, mat_gear, mat_dt, stage_speeds;
  bool help = false, gear_control = false, force = false, no_plots = false, json = false,
       quiet = false;
  // a repeated option is parsed (the last one) and then refused below, unless it repeats
  // the same value
  const auto last = CLI::MultiOptionPolicy::TakeLast;
  // name -> target, in one table so that every option has the same policy
  const std::vector<std::pair<const char*, std::string*>> values{
      {"--study", &study},
      {"--cycle", &cycle},
      {"--soc-points", &soc_points},
      {"--temp-points", &temp_points},
      {"--control-points", &control_points},
      {"--soc0", &soc0},
      {"--temp0", &temp0},
      {"--soc-final", &soc_final},
      {"--temp-final", &temp_final},
      {"--final-state", &final_state},
      {"--infeasible-cost", &infeasible},
      {"--forward", &forward},
      {"--threads", &threads},
      {"--kernel", &kernel},
      {"--battery", &battery},
      {"--data-dir", &data_dir},
      {"--out", &out},
      {"--vehicle", &vehicle},
      {"--mat-time", &mat_time},
      {"--mat-speed", &mat_speed},
      {"--mat-accel", &mat_accel},
      {"--mat-gear", &mat_gear},
      {"--mat-dt", &mat_dt},
      {"--stage-speeds", &stage_speeds}};
  for (const auto& [name, target] : values)
    app.add_option(name, *target)->multi_option_policy(last);
  app.add_flag("-h,--help", help);
  app.add_flag("--gear-control", gear_control);
  app.add_flag("--force", force);
  app.add_flag("--no-plots", no_plots);
  app.add_flag("--json", json);
  app.add_flag("--quiet", quiet);

  std::vector<const char*> argv{"phev_study"};
  for (const auto& s : args) argv.push_back(s.c_str());
  try {
    app.parse(static_cast<int>(argv.size()), argv.data());
  } catch (const CLI::Error& e) {
    // CLI11 says e.g. "--out: 1 required TEXT missing" (an option at the end without value)
    const std::string w = e.what();
    const auto colon = w.find(':');
    const std::string opt = colon != std::string::npos && w.rfind("--", 0) == 0
                                ? w.substr(0, colon)
                                : std::string("argument");
    bad_arg(opt, "a value after it", "nothing");
  }
  if (help) {
    a.help = true;
    return a;
  }
  const auto rest = app.remaining();
  if (!rest.empty()) bad_arg("argument", "an option listed by --help", rest.front());
  // CLI11 takes the next argument as the value even when it is an option: --out --force
  for (const auto& [name, target] : values) {
    if (app.count(name) && target->rfind("--", 0) == 0)
      bad_arg(name, "a value after it", *target,
              "the value is an option; give " + std::string(name) + " its value first");
    // two different values of one option (--vehicle a.json --vehicle b.json): which one the
    // user meant is unknown, as with a key twice in a vehicle file
    const std::vector<std::string> all = app.get_option(name)->results();
    for (const auto& v : all)
      if (v != all.front())
        throw dpems::InvalidInput(
            "phev_study: " + std::string(name) + ": expected the option once, got it " +
            std::to_string(all.size()) + " times with different values ('" +
            dpems::hev::detail::shown(all.front()) + "', '" + dpems::hev::detail::shown(v) +
            "'). Hint: remove all but one of them; see phev_study --help");
  }
  auto given = [&](const char* name) { return app.count(name) > 0; };

  if (given("--study")) {
    a.study = study;
    if (study != "A" && study != "B" && study != "C" && study != "all")
      bad_arg("--study", "A, B, C or all", study);
  }
  if (given("--cycle")) {
    check_path("--cycle", cycle, "a file path");
    a.cycle = cycle;
    a.cycle_given = true;
  }
  const std::size_t maxp = dpems::hev::StudySettings::max_axis_points;
  if (given("--soc-points")) a.st.soc_points = to_count("--soc-points", soc_points, 2, maxp);
  if (given("--temp-points")) a.st.temp_points = to_count("--temp-points", temp_points, 2, maxp);
  if (given("--control-points"))
    a.st.control_points = to_count("--control-points", control_points, 2, maxp);
  if (given("--soc0")) a.st.soc0 = to_double("--soc0", soc0);
  if (given("--temp0")) a.st.temp0_C = to_double("--temp0", temp0);
  if (given("--soc-final"))
    std::tie(a.st.soc_final_lo, a.st.soc_final_hi) = to_range("--soc-final", soc_final);
  if (given("--temp-final"))
    std::tie(a.st.temp_final_lo_C, a.st.temp_final_hi_C) = to_range("--temp-final", temp_final);
  if (given("--final-state")) {
    const std::string& v = final_state;
    a.st.accurate_final_state = v == "auto";
    if (v == "level-set" || v == "level_set")
      a.st.options.final_state = dpems::FinalStateMethod::level_set;
    else if (v == "boundary-line" || v == "boundary_line")
      a.st.options.final_state = dpems::FinalStateMethod::boundary_line;
    else if (v == "penalty")
      a.st.options.final_state = dpems::FinalStateMethod::penalty;
    else if (v != "auto")
      bad_arg("--final-state", "auto, level-set, boundary-line or penalty", v);
  }
  if (given("--infeasible-cost"))
    a.st.options.infeasible_cost = to_double("--infeasible-cost", infeasible);
  if (given("--forward")) {
    if (forward == "auto")
      a.st.options.forward = dpems::ForwardMode::automatic;
    else if (forward == "policy")
      a.st.options.forward = dpems::ForwardMode::policy;
    else if (forward == "value")
      a.st.options.forward = dpems::ForwardMode::value;
    else
      bad_arg("--forward", "auto, policy or value", forward);
  }
  if (given("--kernel")) {
    if (kernel == "auto")
      a.st.options.kernel = dpems::Kernel::automatic;
    else if (kernel == "avx512")
      a.st.options.kernel = dpems::Kernel::avx512;
    else if (kernel == "avx2")
      a.st.options.kernel = dpems::Kernel::avx2;
    else if (kernel == "portable")
      a.st.options.kernel = dpems::Kernel::portable;
    else
      bad_arg("--kernel", "auto, avx512, avx2 or portable", kernel);
  }
  if (given("--threads"))
    a.st.options.threads = static_cast<unsigned>(to_count("--threads", threads, 0, 1024));
  a.st.gear_control = gear_control;
  if (given("--vehicle")) {
    check_path("--vehicle", vehicle, "a file path");
    a.vehicle = vehicle;
  }
  for (const auto& [opt, from, to] : {std::tuple{"--mat-time", &mat_time, &a.mat_time},
                                      std::tuple{"--mat-speed", &mat_speed, &a.mat_speed},
                                      std::tuple{"--mat-accel", &mat_accel, &a.mat_accel},
                                      std::tuple{"--mat-gear", &mat_gear, &a.mat_gear}})
    if (given(opt)) {
      if (from->empty()) bad_arg(opt, "a MATLAB variable name", *from);
      *to = *from;
    }
  if (given("--mat-dt")) {
    a.mat_dt_s = to_double("--mat-dt", mat_dt);
    if (!(a.mat_dt_s > 0)) bad_arg("--mat-dt", "a stage duration > 0 s", mat_dt);
  }
  if (given("--stage-speeds")) {
    if (stage_speeds == "start")
      a.stage_speeds = dpems::hev::StageSpeed::start;
    else if (stage_speeds == "end")
      a.stage_speeds = dpems::hev::StageSpeed::end;
    else if (stage_speeds != "mean")
      bad_arg("--stage-speeds", "mean, start or end", stage_speeds);
  }
  if (given("--battery")) {
    a.battery_given = true;
    a.battery = battery;
    if (battery != "reference" && battery != "temp-dependent" && battery != "both")
      bad_arg("--battery", "reference, temp-dependent or both", battery);
  }
  if (given("--data-dir")) {
    check_path("--data-dir", data_dir, "a folder path");
    a.data_dir = data_dir;
  }
  if (given("--out")) {
    check_path("--out", out, "a folder path");
    a.out = out;
  }
  a.force = force;
  a.plots = !no_plots;
  a.json = json;
  a.quiet = quiet;

  if (a.cycle.empty()) a.cycle = a.data_dir + "/cycles/jn1015_with_gears.csv";
  a.st.coupled_cell_csv = a.data_dir + "/parallel_hev/li_ion_cell_by_temperature.csv";
  if (!a.vehicle.empty() && !base) return a;  // validated with the file's settings
  a.st.validate();
  return a;
}

}  // namespace phev
