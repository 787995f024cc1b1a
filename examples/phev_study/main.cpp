// phev_study: the paper's three studies on the reference parallel HEV (docs/paper-reproduction.md).
// With no arguments: studies A, B and C (and C with a temperature-dependent pack) on the bundled
// JN-1015 cycle with gears, a table beside the paper's figures, and results in results/.
//
// Phases of a run: arguments; output folder (locked, files claimed); inputs and every study's
// settings checked; studies solved (backward, forward); results written into a staging folder;
// plots drawn there by gnuplot (a child process with an argument vector, never a shell); the
// result set swapped in. SIGINT, SIGTERM and SIGHUP end the run in any phase with exit status
// 128 + signal and the earlier result set whole (docs/errors.md).

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include <dpems/dpems.hpp>
#include <dpems/hev/mat.hpp>
#include <dpems/hev/series_hev.hpp>
#include <dpems/hev/vehicle_file.hpp>

#include "args.hpp"
#include "output.hpp"
#include "pipeline.hpp"
#include "runtime.hpp"
#include "studies.hpp"
#include "sweep.hpp"

namespace {

using phev::Args;
using phev::check_signal;
using phev::g_signal;
using phev::Interrupted;
using phev::phase;
using phev::PlotOutcome;
using phev::signal_name;

// ---- results as text ---------------------------------------------------------------------------
std::string csv_of(const dpems::hev::StudyResult& r) {
  std::ostringstream o;
  for (std::size_t j = 0; j < r.columns.size(); ++j) o << (j ? "," : "") << r.columns[j].name;
  o << "\n";
  const std::size_t n = r.columns.empty() ? 0 : r.columns[0].values.size();
  for (std::size_t k = 0; k < n; ++k) {
    for (std::size_t j = 0; j < r.columns.size(); ++j)
      o << (j ? "," : "") << phev::fmt(r.columns[j].values[k]);
    o << "\n";
  }
  return o.str();
}

std::string fixed(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

/// The paper's setup: the built-in reference vehicle on JN-1015 with its gears (only there are
/// the paper's figures a comparison).
bool paper_setup(const Args& a, const dpems::hev::DriveCycle& cyc) {
  return a.vehicle.empty() && cyc.name == "jn1015_with_gears.csv";
}

void print_table(std::FILE* f, const std::vector<dpems::hev::StudyResult>& rs, bool paper) {
  const auto status = [](const dpems::hev::StudyResult& r) {
    return std::string(dpems::to_string(r.status));  // as summary.json says it
  };
  int sw = 9;  // the status column: as wide as its longest entry (target_unreachable: 18)
  for (const auto& r : rs) sw = std::max(sw, static_cast<int>(status(r).size()));
  std::fprintf(f, "\n%-10s %-*s %13s %7s %9s %8s %7s %8s %7s %7s %8s\n", "study", sw, "status",
               "fuel L/100km", "paper", "fuel kg", "SOC_N", "peak C", "paper", "final C", "paper",
               "wall s");
  for (const auto& r : rs) {
    const char* pf = !paper ? "-" : r.study == "A" ? "4.3" : (r.study == "C" ? "5.1" : "");
    const char* pp = !paper ? "-" : r.study == "B" ? "57.2" : "";
    const char* pn = !paper ? "-" : r.study == "C" ? "25.45" : "";
    std::fprintf(f, "%-10s %-*s %13s %7s %9s %8s %7s %8s %7s %7s %8.2f\n", r.study.c_str(), sw,
                 status(r).c_str(), fixed(r.fuel_l_per_100km, 3).c_str(), pf,
                 fixed(r.fuel_kg, 4).c_str(), fixed(r.final_soc, 4).c_str(),
                 fixed(r.peak_temp_C, 2).c_str(), pp, fixed(r.final_temp_C, 2).c_str(), pn,
                 r.wall_s);
  }
  std::fprintf(f, "\nfuel density %.3f kg/L (assumed); %s\n",
               rs.empty() ? 0.745 : rs[0].fuel_density_kg_per_l,
               paper ? "paper figures from its Section V."
                     : "no paper figures: they are for the reference vehicle on JN-1015.");
}

/// True when study `s` ran and has its trajectory (the plots draw only those).
bool has_trajectory(const std::vector<dpems::hev::StudyResult>& rs, const std::string& s) {
  for (const auto& r : rs)
    if (r.study == s && r.column("soc")) return true;
  return false;
}

/// True when a vehicle file's gearbox is not the reference 6-speed (other total ratios): the
/// gears of jn1015_with_gears.csv were not written for it.
bool other_gearbox(const dpems::hev::VehicleFile& vf) {
  return !vf.is_series() && vf.parallel.transmission.ratios != dpems::hev::Transmission{}.ratios;
}

// gnuplot script for the paper's Figs. 5-10; writes <name>.png/.svg.part, renamed afterwards.
std::string plot_script(const std::vector<dpems::hev::StudyResult>& rs,
                        const dpems::hev::StudySettings& st, const std::string& term,
                        const std::string& ext, bool series, bool paper) {
  auto has = [&](const std::string& s) { return has_trajectory(rs, s); };
  // the paper's figure numbers only for the paper's vehicle (a trial's own car had them too)
  const std::string fig_soc = paper ? " (paper Figs. 6 and 9)" : "",
                    fig_split = paper ? " (paper Fig. 7)" : "";
  std::ostringstream g;
  g << "set datafile separator ','\nset datafile missing ''\nset grid\nset key outside top center "
       "horizontal\n";
  g << "set terminal " << term << "\n";
  const std::string first = has("A") ? "A" : (has("C") ? "C" : "B");
  g << "set output 'cycle." << ext << ".part'\nset multiplot layout 2,1 title 'Drive cycle'\n"
    << "set ylabel 'speed [km/h]'\nplot 'study_" << first
    << ".csv' using 'time_s':(column('speed_mps')*3.6) with lines lw 1.5 title 'speed'\n";
  if (series)
    g << "set xlabel 'time [s]'\nset ylabel 'motor speed [rad/s]'\nplot 'study_" << first
      << ".csv' using 'time_s':'motor_speed_rad_s' with lines lw 1.5 title 'traction motor'\n"
         "unset multiplot\n";
  else
    g << "set xlabel 'time [s]'\nset ylabel 'gear'\nset yrange [0:7]\nplot 'study_" << first
      << ".csv' using 'time_s':'gear' with steps lw 1.5 title 'gear'\nunset multiplot\n"
         "set yrange [*:*]\n";
  g << "set output 'soc." << ext << ".part'\nset title 'Battery SOC" << fig_soc << "'\n"
    << "set xlabel 'time [s]'\nset ylabel 'SOC [-]'\n"
    << "set arrow 1 from graph 0, first " << st.soc_lo << " to graph 1, first " << st.soc_lo
    << " nohead dt 2 lc 'gray'\nset arrow 2 from graph 0, first " << st.soc_hi
    << " to graph 1, first " << st.soc_hi << " nohead dt 2 lc 'gray'\n"
    << "set arrow 3 from graph 0.995, first " << st.soc_final_lo << " to graph 0.995, first "
    << st.soc_final_hi << " nohead lw 6 lc 'red'\nset label 1 'target' at graph 0.93, first "
    << st.soc_final_hi << " offset 0,0.7 tc 'red'\nset yrange [" << st.soc_lo - 0.01 << ":"
    << st.soc_hi + 0.01 << "]\nplot ";
  std::string sep;
  for (const char* s : {"A", "C", "C-coupled"})
    if (has(s)) {
      g << sep << "'study_" << s << ".csv' using 'time_s':'soc' with lines lw 1.5 title 'study "
        << s << "'";
      sep = ", ";
    }
  if (has("A"))
    g << ", 'study_A.csv' using 'time_s':'reachable_soc_lo' with lines dt 3 lc 'black' title "
         "'A: SOC range that reaches the target', '' using 'time_s':'reachable_soc_hi' with "
         "lines dt 3 lc 'black' notitle";
  g << "\nunset arrow\nunset label\nset yrange [*:*]\n";
  if (series) {
    g << "set output 'split." << ext
      << ".part'\nset title 'Power flows (series hybrid)'\nset xlabel 'time [s]'\n"
      << "set ylabel 'power [kW]'\nplot 'study_" << first
      << ".csv' using 'time_s':(column('generator_power_W')/1000) with steps title 'generator', "
      << "'' using 'time_s':(column('motor_power_W')/1000) with steps title 'traction motor', "
      << "'' using 'time_s':(column('battery_power_W')/1000) with steps title 'battery'\n";
  } else {
    g << "set output 'split." << ext << ".part'\nset multiplot layout 2,1 title 'Torque split"
      << fig_split << "'\n"
      << "set title ''\nset ylabel 'u [-]'\nset yrange [-1.1:1.1]\nplot ";
    sep.clear();
    for (const char* s : {"A", "C"})
      if (has(s)) {
        // u is arbitrary at standstill (every split gives the same result): drawn while moving.
        g << sep << "'study_" << s
          << ".csv' using 'time_s':(column('speed_mps') > 0 ? column('u') : NaN) with steps lw 1 "
             "title 'u, study "
          << s << "'";
        sep = ", ";
      }
    g << "\nset yrange [*:*]\nset xlabel 'time [s]'\nset ylabel 'torque [N m]'\nplot '"
      << "study_" << first << ".csv' using 'time_s':'engine_torque_Nm' with steps title 'engine', "
      << "'' using 'time_s':'motor_torque_Nm' with steps title 'motor', "
      << "'' using 'time_s':(-column('brake_torque_Nm')) with steps title 'brake'\nunset "
         "multiplot\n";
  }
  if (!has("B") && !has("C") && !has("C-coupled")) return g.str();  // no temperature to draw
  g << "set output 'temperature." << ext << ".part'\n"
    << "set title 'Battery temperature without (B, Fig. 8) and with thermal state (C, Fig. 10)'\n"
    << "set xlabel 'time [s]'\nset ylabel 'temperature [C]'\n"
    << "set arrow 1 from graph 0, first " << st.temp_lo_C << " to graph 1, first " << st.temp_lo_C
    << " nohead dt 2 lc 'gray'\nset arrow 2 from graph 0, first " << st.temp_hi_C
    << " to graph 1, first " << st.temp_hi_C << " nohead dt 2 lc 'gray'\n"
    << "set arrow 3 from graph 0.995, first " << st.temp_final_lo_C << " to graph 0.995, first "
    << st.temp_final_hi_C << " nohead lw 6 lc 'red'\nset label 1 'target' at graph 0.93, first "
    << st.temp_final_hi_C << " offset 0,0.7 tc 'red'\nset yrange [" << st.temp_lo_C - 2
    << ":*]\nplot ";
  sep.clear();
  for (const char* s : {"B", "C", "C-coupled"})
    if (has(s)) {
      g << sep << "'study_" << s << ".csv' using 'time_s':'temp_C' with lines lw 1.5 title 'study "
        << s << "'";
      sep = ", ";
    }
  g << "\nunset arrow\nunset label\nset yrange [*:*]\nunset output\n";
  return g.str();
}

using json = nlohmann::ordered_json;
json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

/// summary.json. Strings (paths) that are not UTF-8 are written with U+FFFD in place of the bad
/// bytes (nlohmann's replace handler), so the file is always valid JSON.
std::string json_of(const std::vector<dpems::hev::StudyResult>& rs, const Args& a,
                    const dpems::hev::DriveCycle& cyc, const std::string& vehicle_name, bool series,
                    const char* gears, const std::vector<std::string>& warnings,
                    const dpems::hev::StudySettings& st) {
  json j;
  j["dpems_version"] = dpems::version;
  j["vehicle"] = {{"file", a.vehicle.empty() ? json(nullptr) : json(a.vehicle)},
                  {"name", vehicle_name},
                  {"architecture", series ? "series" : "parallel"}};
  j["cycle"] = {{"file", a.cycle},
                {"stages", cyc.size()},
                {"distance_m", num(cyc.distance_m())},
                {"dt_s", num(cyc.dt_s)},
                {"gears", gears}};
  j["settings"] = {
      {"final_state",
       a.st.accurate_final_state ? "auto" : dpems::to_string(a.st.options.final_state)},
      {"forward", dpems::to_string(a.st.options.forward)},
      // 0 asks for the automatic value; each study reports the one it used
      {"infeasible_cost",
       a.st.options.infeasible_cost == 0 ? json("auto") : num(a.st.options.infeasible_cost)},
      {"gear_control", a.st.gear_control},
      {"soc0", num(a.st.soc0)},
      {"temp0_c", num(a.st.temp0_C)},
      {"soc_final", {num(a.st.soc_final_lo), num(a.st.soc_final_hi)}},
      {"temp_final_c", {num(a.st.temp_final_lo_C), num(a.st.temp_final_hi_C)}}};
  // the paper's figures compare only with its own setup
  if (paper_setup(a, cyc))
    j["paper"] = {{"A_fuel_l_per_100km", 4.3},
                  {"B_peak_temp_c", 57.2},
                  {"C_fuel_l_per_100km", 5.1},
                  {"C_final_temp_c", 25.45}};
  else
    j["paper"] = nullptr;
  json studies = json::array();
  for (const auto& r : rs) {
    const auto& d = r.diagnostics;
    studies.push_back({{"study", r.study},
                       {"description", r.description},
                       {"status", dpems::to_string(r.status)},
                       {"message", r.message},
                       {"fuel_kg", num(r.fuel_kg)},
                       {"fuel_l_per_100km", num(r.fuel_l_per_100km)},
                       {"fuel_density_kg_per_l", num(r.fuel_density_kg_per_l)},
                       {"final_soc", num(r.final_soc)},
                       {"peak_temp_c", num(r.peak_temp_C)},
                       {"final_temp_c", num(r.final_temp_C)},
                       {"min_temp_c", num(r.min_temp_C)},
                       {"soc_points", r.soc_points},
                       {"temp_points", r.temp_points},
                       {"control_points", r.control_points},
                       {"stages", r.stages},
                       {"evaluations", r.evaluations},
                       {"wall_s", num(r.wall_s)},
                       {"backward_s", num(d.backward_s)},
                       {"forward", dpems::to_string(d.forward_mode)},
                       {"value_forward_stages", d.value_forward_stages},
                       {"start_cost", num(d.start_cost)},
                       {"threads", d.threads},
                       {"infeasible_share", num(d.infeasible_share)},
                       {"peak_bytes_estimate", d.memory.total()},
                       {"kernel", dpems::to_string(d.kernel)},
                       {"model_form", dpems::to_string(d.model_form)},
                       {"threads_requested", d.threads_requested},
                       {"infeasible_cost", num(d.infeasible_cost)},
                       {"window_blocks", d.kernel_paths.window},
                       {"gather_blocks", d.kernel_paths.gather},
                       {"consecutive_blocks", d.kernel_paths.consecutive},
                       {"warnings", dpems::hev::detail::solve_warnings(r, st)}});
  }
  j["studies"] = studies;
  // (what stderr said about the inputs; a trial's 98.8 degC pack read as plain optimal here)
  j["warnings"] = warnings;
  return j.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
}

// ---- plots -------------------------------------------------------------------------------------

/// The paper's figures with gnuplot (run_gnuplot: a child process, no shell).
PlotOutcome make_plots(phev::OutputDir& out, const std::vector<dpems::hev::StudyResult>& rs,
                       const dpems::hev::StudySettings& st, bool quiet, bool series, bool paper,
                       std::string& problem) {
  const std::string script =
      plot_script(rs, st, "pngcairo size 1000,600 font ',10'", "png", series, paper) +
      plot_script(rs, st, "svg size 1000,600 dynamic font ',10'", "svg", series, paper);
  // the plots the script draws: the temperature only with study B or C (plot_script)
  const bool temperature =
      has_trajectory(rs, "B") || has_trajectory(rs, "C") || has_trajectory(rs, "C-coupled");
  std::vector<std::string> outputs;
  for (const char* name : {"cycle", "soc", "split", "temperature"})
    for (const char* ext : {"png", "svg"})
      if (temperature || std::string(name) != "temperature")
        outputs.push_back(std::string(name) + "." + ext);
  std::vector<std::string> drawn;
  const PlotOutcome r = phev::run_gnuplot(out, script, outputs, problem, &drawn);
  std::string names;  // the plots this run's studies made (study A has no temperature plot)
  for (const auto& f : drawn)
    if (f.size() > 4 && f.compare(f.size() - 4, 4, ".png") == 0)
      names += (names.empty() ? "" : ", ") + f.substr(0, f.size() - 4);
  if (r == PlotOutcome::drawn && !quiet && !names.empty())
    std::fprintf(stderr, "plots: %s (.png, .svg) in %s\n", names.c_str(),
                 out.path().string().c_str());
  return r;
}

/// The files this run reads: the cycle, the vehicle file and its maps, or the reference
/// vehicle's data (every file of its folder). None of them may be written over.
std::vector<std::string> input_files(const Args& a, const dpems::hev::VehicleFile* vf) {
  std::vector<std::string> in{a.cycle};
  if (vf) {
    in.push_back(a.vehicle);
    in.insert(in.end(), vf->files.begin(), vf->files.end());
    return in;
  }
  std::error_code ec;
  for (std::filesystem::directory_iterator it(a.data_dir + "/parallel_hev", ec), end;
       !ec && it != end; it.increment(ec))
    in.push_back(it->path().string());
  return in;
}

std::vector<std::string> planned_files(const Args& a) {
  std::vector<std::string> planned{"summary.json"};
  if (a.want_a()) planned.push_back("study_A.csv");
  if (a.want_b()) planned.push_back("study_B.csv");
  if (a.want_c_reference()) planned.push_back("study_C.csv");
  if (a.want_c_coupled()) planned.push_back("study_C-coupled.csv");
  if (a.plots) {
    planned.push_back("plots.gp");
    for (const char* n : {"cycle", "soc", "split", "temperature"})
      for (const char* e : {".png", ".svg"}) planned.push_back(std::string(n) + e);
  }
  return planned;
}

int run(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  Args a = phev::parse_args(args);
  if (a.help) {
    std::cout << phev::usage;
    return 0;
  }
  std::optional<dpems::hev::VehicleFile> vf;
  if (!a.vehicle.empty()) {
    vf = dpems::hev::load_vehicle_file(a.vehicle, dpems::hev::mat_array_reader());
    a = phev::parse_args(args, &vf->settings);
    apply_vehicle(a, *vf);
    // The default cycle's gears are the reference 6-speed's: a parallel vehicle with other
    // ratios runs the same cycle without them, in the gears of its own shift rule.
    if (!a.cycle_given && !a.st.gear_control && other_gearbox(*vf)) {
      a.cycle = a.data_dir + "/cycles/jn1015.csv";
      if (!a.quiet)
        std::fprintf(stderr,
                     "phev_study: note: no --cycle: JN-1015 (%s) in the gears of the vehicle's "
                     "shift rule; jn1015_with_gears.csv prescribes the reference 6-speed's gears, "
                     "not this gearbox's\n",
                     a.cycle.c_str());
    }
  }
  const bool series = vf && vf->is_series();
  const std::string vehicle_name =
      vf ? (vf->name.empty() ? vf->path : vf->name) : std::string("reference parallel HEV");
  phase("output folder");
  phev::OutputDir out(a.out, a.force);  // locked from here to the end of the run
  // a sweep's merged results in the same folder would be replaced by this run's (a trial lost
  // sweep.csv and its plots that way)
  if (!a.force && out.previous_set().count("sweep.csv"))
    throw phev::OutputError("phev_study: output folder " + a.out +
                            ": expected a folder for this run's results, got one that holds the "
                            "merged results of a sweep (sweep.csv and its plots), which this run "
                            "would replace. Hint: choose another --out, or pass --force to replace "
                            "them (the sweep's cases/ stay, and --merge writes them again)");
  // (the inputs first: a result name that is one of them is refused as such, --force or not)
  out.protect(input_files(a, vf ? &*vf : nullptr), planned_files(a));

  // Inputs and every study's settings, before the first solve.
  phase("checking inputs");
  const auto hev = vf ? vf->parallel : dpems::hev::ParallelHev::load(a.data_dir);
  dpems::hev::DriveCycle cyc = phev::load_study_cycle(a);
  // a cycle's own gears on a gearbox they were not written for: said, as the default's are
  if (vf && cyc.has_gears && !a.st.gear_control && a.cycle_given && !a.quiet && other_gearbox(*vf))
    std::fprintf(stderr,
                 "phev_study: note: %s prescribes its gears (its gear column): the vehicle's "
                 "shift rule is not used, and its gearbox's ratios differ from the reference "
                 "6-speed's; for the shift rule, pass a speed trace (time_s, speed_mps), e.g. "
                 "%s/cycles/jn1015.csv\n",
                 a.cycle.c_str(), a.data_dir.c_str());
  // where the gears come from, for summary.json (prepare_studies gives a trace the shift rule's)
  const char* gears = series              ? "none"
                      : a.st.gear_control ? "dp"
                      : cyc.has_gears     ? "cycle"
                                          : "shift_rule";
  std::vector<std::string> warnings;
  phev::prepare_studies(a, vf ? &*vf : nullptr, hev, cyc, &warnings);
  for (const auto& w : warnings) std::fprintf(stderr, "phev_study: warning: %s\n", w.c_str());
  check_signal();

  std::string current;
  auto t_solve = std::chrono::steady_clock::now();
  // Progress on stderr for solves longer than a second: a line updated in place on a
  // terminal (at most 4 times a second), one closing line otherwise. The callback also marks
  // the phases (the forward simulation starts when the last backward stage is done).
  const bool tty = ::isatty(2) != 0;
  double last_shown = 0.0;
  auto st = a.st;
  st.options.cancel = &phev::g_cancel;
  st.options.progress = [&](std::size_t done, std::size_t total) {
    if (done == 1) phase("backward");
    if (done == total) phase("forward");
    if (a.quiet) return;
    const double el = dpems::detail::seconds_since(t_solve);
    if (el < 1.0) return;
    if (done == total) {
      std::fprintf(stderr, "%s  study %s: backward pass %zu/%zu stages in %.1f s\n",
                   tty ? "\r" : "", current.c_str(), done, total, el);
    } else if (tty && el - last_shown >= 0.25) {
      last_shown = el;
      std::fprintf(stderr, "\r  study %s: backward pass %zu/%zu stages (%.0f%%, %.1f s)",
                   current.c_str(), done, total, 100.0 * double(done) / double(total), el);
    }
  };
  auto begin = [&](const std::string& s) {
    current = s;
    t_solve = std::chrono::steady_clock::now();
    last_shown = 0.0;
    phev::g_phase = "study " + s;
  };

  std::vector<dpems::hev::StudyResult> rs;
  try {
    rs = phev::run_studies(a, vf ? &*vf : nullptr, hev, cyc, st, begin, phev::check_signal);
  } catch (...) {
    dpems::hev::detail::rethrow_in_cli_words("phev_study: study " + current + ": ");
  }

  for (const auto& r : rs)
    if (r.diagnostics.threads < r.diagnostics.threads_requested)
      std::fprintf(stderr,
                   "phev_study: warning: study %s ran on %u of the %u threads asked for: the "
                   "system refused to start more (a process limit, ulimit -u?)\n",
                   r.study.c_str(), r.diagnostics.threads, r.diagnostics.threads_requested);
  for (const auto& r : rs)
    for (const auto& w : dpems::hev::detail::solve_warnings(r, st))
      std::fprintf(stderr, "phev_study: warning: %s\n", w.c_str());
  phase("writing");
  for (const auto& r : rs)
    if (!r.columns.empty()) {
      out.write("study_" + r.study + ".csv", csv_of(r));
      check_signal();
    }
  const std::string js = json_of(rs, a, cyc, vehicle_name, series, gears, warnings, st);
  out.write("summary.json", js);
  check_signal();
  PlotOutcome plots = PlotOutcome::drawn;
  std::string plot_problem;
  // no study with a trajectory: nothing to draw (the script read a study file that is not
  // there, and the run said gnuplot failed)
  const bool drawable = has_trajectory(rs, "A") || has_trajectory(rs, "B") ||
                        has_trajectory(rs, "C") || has_trajectory(rs, "C-coupled");
  if (a.plots && !drawable && !a.quiet)
    std::fprintf(stderr, "phev_study: no plots: no study has a trajectory to draw\n");
  if (a.plots && drawable) {
    plots = make_plots(out, rs, a.st, a.quiet, series, a.vehicle.empty(), plot_problem);
    if (plots == PlotOutcome::failed) phev::keep_plot_log(out, plot_problem);
    check_signal();
  }
  phase("commit");
  // a signal from here waits until the new set is in place (phase "swap")
  if (!out.commit([] { return g_signal != 0; }, [](const std::string& p) { phase(p); }))
    throw Interrupted{"commit"};
  if (const std::string w = out.staging_left(); !w.empty()) std::fprintf(stderr, "%s\n", w.c_str());
  for (const auto& n : out.kept_inputs())
    std::fprintf(stderr,
                 "phev_study: kept %s: this run read it as an input, so it stays as it is and is "
                 "no longer one of the results\n",
                 (out.path() / n).string().c_str());
  for (const auto& n : out.kept_changed())
    std::fprintf(stderr,
                 "phev_study: kept %s: it changed (or was made read-only) since an earlier run "
                 "wrote it, so it stays as it is and is no longer one of the results\n",
                 (out.path() / n).string().c_str());

  std::FILE* table = a.json ? stderr : stdout;  // with --json, stdout carries only the JSON
  if (!a.quiet) {
    // (the top speed shows a cycle in km/h read as m/s that no warning caught)
    double top = 0;
    for (const auto& w : cyc.stages) top = std::max(top, w.speed_mps);
    std::fprintf(table, "dpems %s — %s on %s (%zu stages, %.1f m, top speed %.1f km/h)\n",
                 dpems::version, vehicle_name.c_str(), cyc.name.c_str(), cyc.size(),
                 cyc.distance_m(), top * 3.6);
    print_table(table, rs, paper_setup(a, cyc));
    std::fprintf(table, "results in %s/ (study_*.csv, summary.json)\n",
                 out.path().string().c_str());
  }
  if (a.json) std::cout << js;  // (flushed by check_stdout, which reports a failed write)
  if (g_signal) {               // arrived while the set was being swapped in: the new set is whole
    std::fprintf(stderr,
                 "\nphev_study: interrupted by %s after the new results were in place in %s\n",
                 signal_name(g_signal), out.path().string().c_str());
    return 128 + g_signal;
  }
  if (plots == PlotOutcome::failed) {
    std::fprintf(stderr,
                 "phev_study: plotting failed: %s. The CSV and JSON results in %s are complete; "
                 "hint: %s\n",
                 plot_problem.c_str(), out.path().string().c_str(),
                 phev::plot_hint(plot_problem).c_str());
  }
  bool all_optimal = true;
  for (const auto& r : rs)
    if (r.status != dpems::Status::optimal) {
      std::fprintf(stderr, "phev_study: study %s ended with status %s: %s\n", r.study.c_str(),
                   dpems::to_string(r.status), r.message.c_str());
      all_optimal = false;
    }
  if (!all_optimal) return 3;
  return plots == PlotOutcome::failed ? 4 : 0;
}

/// Standard streams the caller closed (`>&-`) would be the descriptors of the first files the
/// run opens: a result file would get the table. Each is opened on a device instead, stdout on
/// /dev/full, so that a write to it fails as a write to a full disk does. Returns whether
/// stdout was closed.
bool open_closed_std_fds() {
  bool out_closed = false;
  for (int fd = 0; fd <= 2; ++fd) {
    if (::fcntl(fd, F_GETFD) != -1 || errno != EBADF) continue;
    // (the lowest free descriptor: fd itself, as the ones below it are open)
    int n = ::open(fd == 1 ? "/dev/full" : "/dev/null", (fd == 0 ? O_RDONLY : O_WRONLY));
    if (n < 0) n = ::open("/dev/null", fd == 0 ? O_RDONLY : O_WRONLY);
    if (n >= 0 && n != fd) {
      ::dup2(n, fd);
      ::close(n);
    }
    out_closed = out_closed || fd == 1;
  }
  return out_closed;
}

/// A table or --json that could not be written to stdout (a full disk behind a redirect,
/// /dev/full, a closed stdout) is an error, not exit 0: a trial's redirected result.json was
/// empty without a word. The result files are complete by then (they are swapped in first).
int check_stdout(int rc, bool closed) {
  errno = 0;
  const bool failed = std::fflush(stdout) != 0 || std::ferror(stdout);
  const int e = errno;
  if (!failed || !(rc == 0 || rc == 3 || rc == 4 || rc == 5)) return rc;
  std::fprintf(stderr,
               "phev_study: expected to write the output (the table, or --json) to standard "
               "output, got %s. Hint: %s; the result files the run reports are complete\n",
               closed ? "a closed standard output (>&-)" : std::strerror(e ? e : EIO),
               closed ? "leave stdout open, or send it to a file" : "free space where stdout goes");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  const bool stdout_closed = open_closed_std_fds();
  phev::install_signal_handlers();
  try {
    if (argc >= 2 && std::string(argv[1]) == "sweep")
      return check_stdout(phev::sweep_main(argc - 2, argv + 2), stdout_closed);
    return check_stdout(run(argc, argv), stdout_closed);
  } catch (const Interrupted& i) {
    std::fprintf(stderr,
                 "\nphev_study: interrupted by %s during %s; no partial results were written "
                 "(the earlier results, if any, are unchanged)\n",
                 signal_name(g_signal), i.phase.c_str());
    return 128 + (g_signal ? g_signal : SIGINT);
  } catch (const dpems::Cancelled&) {
    std::fprintf(stderr,
                 "\nphev_study: interrupted by %s during the backward pass; no partial results "
                 "were written (the earlier results, if any, are unchanged)\n",
                 signal_name(g_signal));
    return 128 + (g_signal ? g_signal : SIGINT);
  } catch (const std::system_error& e) {
    std::fprintf(stderr,
                 "phev_study: expected the system resources to run (threads, processes), got: "
                 "%s. Hint: raise the process limit (ulimit -u), or pass --threads 1\n",
                 e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr,
                 "phev_study: expected enough memory, got an allocation failure. Hint: use fewer "
                 "grid points (--soc-points, --temp-points, --control-points)\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
