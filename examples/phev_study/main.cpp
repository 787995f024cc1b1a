// phev_study: the paper's three studies on the reference parallel HEV (docs/paper-reproduction.md).
// With no arguments: studies A, B and C (and C with a temperature-dependent pack) on the bundled
// JN-1015 cycle with gears, a table beside the paper's figures, and results in results/.

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <dpems/dpems.hpp>
#include "studies.hpp"

#include "output.hpp"

namespace {

std::atomic<bool> g_interrupted{false};
extern "C" void on_sigint(int) { g_interrupted.store(true); }

struct Args {
  std::string study = "all";
  std::string cycle;
  std::string data_dir = DPEMS_DATA_DIR;
  std::string out = "results";
  std::string battery = "both";
  bool json = false, plots = true, force = false, quiet = false;
  dpems::hev::StudySettings st;
};

const char* usage =
    "usage: phev_study [options]\n"
    "Runs the studies of the reference parallel HEV (Mousaei, 'Improving Energy Management of\n"
    "Hybrid Electric Vehicles by Considering Battery Electric-Thermal Model'):\n"
    "  A  DP with state SOC            B  battery temperature along A's optimum\n"
    "  C  DP with states SOC and battery temperature\n"
    "\n"
    "options (defaults reproduce the reference):\n"
    "  --study A|B|C|all        which studies (B needs A and runs it; default all)\n"
    "  --cycle FILE             drive cycle: per-stage table with gears, or a time_s,speed_mps\n"
    "                           trace (gears from the speed-based shift rule unless\n"
    "                           --gear-control); default data/cycles/jn1015_with_gears.csv\n"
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
    "  --infeasible-cost X      penalty of infeasible arcs, DPM's MyInf (1e10)\n"
    "  --forward auto|policy|value       forward simulation (auto: value if it fits)\n"
    "  --threads N              threads of the backward pass (0 = all cores)\n"
    "  --gear-control           let the DP pick the gear (a second, discrete control)\n"
    "  --battery reference|temp-dependent|both   pack electrics of study C (both)\n"
    "  --data-dir DIR           folder with cycles/ and parallel_hev/ (the repository's data/)\n"
    "  --out DIR                output folder (results)\n"
    "  --force                  overwrite files in --out that phev_study did not create\n"
    "  --no-plots               do not run gnuplot\n"
    "  --json                   print summary.json to stdout\n"
    "  --quiet                  no table, no progress\n"
    "  --help                   this text\n"
    "\n"
    "outputs in --out: study_<X>.csv trajectories, summary.json, plots (PNG and SVG) when\n"
    "gnuplot is installed.\n";

[[noreturn]] void bad_arg(const std::string& opt, const std::string& expected,
                          const std::string& got) {
  throw dpems::InvalidInput("phev_study: " + opt + ": expected " + expected + ", got '" + got +
                            "'. Hint: see phev_study --help");
}

double to_double(const std::string& opt, const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !std::isfinite(v)) bad_arg(opt, "a number", s);
  return v;
}
std::size_t to_count(const std::string& opt, const std::string& s, std::size_t min) {
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || v < static_cast<long long>(min))
    bad_arg(opt, "a whole number >= " + std::to_string(min), s);
  return static_cast<std::size_t>(v);
}
std::pair<double, double> to_range(const std::string& opt, const std::string& s) {
  const auto comma = s.find(',');
  if (comma == std::string::npos) bad_arg(opt, "LO,HI", s);
  const double lo = to_double(opt, s.substr(0, comma)), hi = to_double(opt, s.substr(comma + 1));
  if (lo > hi) bad_arg(opt, "LO <= HI", s);
  return {lo, hi};
}

Args parse(int argc, char** argv) {
  Args a;
  a.st.options.threads = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string o = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) bad_arg(o, "a value after it", "nothing");
      return argv[++i];
    };
    if (o == "--help" || o == "-h") {
      std::cout << usage;
      std::exit(0);
    } else if (o == "--study") {
      a.study = val();
      if (a.study != "A" && a.study != "B" && a.study != "C" && a.study != "all")
        bad_arg(o, "A, B, C or all", a.study);
    } else if (o == "--cycle") {
      a.cycle = val();
    } else if (o == "--soc-points") {
      a.st.soc_points = to_count(o, val(), 2);
    } else if (o == "--temp-points") {
      a.st.temp_points = to_count(o, val(), 2);
    } else if (o == "--control-points") {
      a.st.control_points = to_count(o, val(), 2);
    } else if (o == "--soc0") {
      a.st.soc0 = to_double(o, val());
    } else if (o == "--temp0") {
      a.st.temp0_C = to_double(o, val());
    } else if (o == "--soc-final") {
      std::tie(a.st.soc_final_lo, a.st.soc_final_hi) = to_range(o, val());
    } else if (o == "--temp-final") {
      std::tie(a.st.temp_final_lo_C, a.st.temp_final_hi_C) = to_range(o, val());
    } else if (o == "--final-state") {
      const std::string v = val();
      a.st.accurate_final_state = v == "auto";
      if (v == "level-set" || v == "level_set")
        a.st.options.final_state = dpems::FinalStateMethod::level_set;
      else if (v == "boundary-line" || v == "boundary_line")
        a.st.options.final_state = dpems::FinalStateMethod::boundary_line;
      else if (v == "penalty")
        a.st.options.final_state = dpems::FinalStateMethod::penalty;
      else if (v != "auto")
        bad_arg(o, "auto, level-set, boundary-line or penalty", v);
    } else if (o == "--infeasible-cost") {
      a.st.options.infeasible_cost = to_double(o, val());
    } else if (o == "--forward") {
      const std::string v = val();
      if (v == "auto")
        a.st.options.forward = dpems::ForwardMode::automatic;
      else if (v == "policy")
        a.st.options.forward = dpems::ForwardMode::policy;
      else if (v == "value")
        a.st.options.forward = dpems::ForwardMode::value;
      else
        bad_arg(o, "auto, policy or value", v);
    } else if (o == "--threads") {
      a.st.options.threads = static_cast<unsigned>(to_count(o, val(), 0));
    } else if (o == "--gear-control") {
      a.st.gear_control = true;
    } else if (o == "--battery") {
      a.battery = val();
      if (a.battery != "reference" && a.battery != "temp-dependent" && a.battery != "both")
        bad_arg(o, "reference, temp-dependent or both", a.battery);
    } else if (o == "--data-dir") {
      a.data_dir = val();
    } else if (o == "--out") {
      a.out = val();
    } else if (o == "--force") {
      a.force = true;
    } else if (o == "--no-plots") {
      a.plots = false;
    } else if (o == "--json") {
      a.json = true;
    } else if (o == "--quiet") {
      a.quiet = true;
    } else {
      bad_arg("argument", "an option listed by --help", o);
    }
  }
  if (a.cycle.empty()) a.cycle = a.data_dir + "/cycles/jn1015_with_gears.csv";
  a.st.coupled_cell_csv = a.data_dir + "/parallel_hev/li_ion_cell_by_temperature.csv";
  a.st.validate();
  return a;
}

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

std::string json_of(const std::vector<dpems::hev::StudyResult>& rs, const Args& a,
                    const dpems::hev::DriveCycle& cyc) {
  using phev::fmt;
  using phev::quote;
  std::ostringstream o;
  o << "{\n  \"dpems_version\": " << quote(dpems::version) << ",\n";
  o << "  \"cycle\": {\"file\": " << quote(a.cycle) << ", \"stages\": " << cyc.size()
    << ", \"distance_m\": " << fmt(cyc.distance_m()) << ", \"dt_s\": " << fmt(cyc.dt_s) << "},\n";
  o << "  \"settings\": {\"final_state\": "
    << quote(a.st.accurate_final_state ? "auto" : dpems::to_string(a.st.options.final_state))
    << ", \"forward\": " << quote(dpems::to_string(a.st.options.forward))
    << ", \"infeasible_cost\": " << fmt(a.st.options.infeasible_cost)
    << ", \"gear_control\": " << (a.st.gear_control ? "true" : "false")
    << ", \"soc0\": " << fmt(a.st.soc0) << ", \"temp0_c\": " << fmt(a.st.temp0_C)
    << ", \"soc_final\": [" << fmt(a.st.soc_final_lo) << ", " << fmt(a.st.soc_final_hi)
    << "], \"temp_final_c\": [" << fmt(a.st.temp_final_lo_C) << ", " << fmt(a.st.temp_final_hi_C)
    << "]},\n";
  o << "  \"paper\": {\"A_fuel_l_per_100km\": 4.3, \"B_peak_temp_c\": 57.2, "
       "\"C_fuel_l_per_100km\": 5.1, \"C_final_temp_c\": 25.45},\n";
  o << "  \"studies\": [\n";
  for (std::size_t i = 0; i < rs.size(); ++i) {
    const auto& r = rs[i];
    o << "    {\"study\": " << quote(r.study) << ", \"description\": " << quote(r.description)
      << ", \"status\": " << quote(dpems::to_string(r.status))
      << ", \"message\": " << quote(r.message) << ",\n     \"fuel_kg\": " << fmt(r.fuel_kg, "null")
      << ", \"fuel_l_per_100km\": " << fmt(r.fuel_l_per_100km, "null")
      << ", \"fuel_density_kg_per_l\": " << fmt(r.fuel_density_kg_per_l)
      << ", \"final_soc\": " << fmt(r.final_soc, "null")
      << ", \"peak_temp_c\": " << fmt(r.peak_temp_C, "null")
      << ", \"final_temp_c\": " << fmt(r.final_temp_C, "null")
      << ", \"min_temp_c\": " << fmt(r.min_temp_C, "null")
      << ",\n     \"soc_points\": " << r.soc_points << ", \"temp_points\": " << r.temp_points
      << ", \"control_points\": " << r.control_points << ", \"stages\": " << r.stages
      << ", \"evaluations\": " << r.evaluations << ", \"wall_s\": " << fmt(r.wall_s)
      << ", \"backward_s\": " << fmt(r.diagnostics.backward_s)
      << ", \"forward\": " << quote(dpems::to_string(r.diagnostics.forward_mode))
      << ", \"value_forward_stages\": " << r.diagnostics.value_forward_stages
      << ", \"threads\": " << r.diagnostics.threads
      << ", \"infeasible_share\": " << fmt(r.diagnostics.infeasible_share, "null")
      << ", \"peak_bytes_estimate\": " << r.diagnostics.memory.total()
      << ", \"kernel\": " << quote(r.diagnostics.kernel)
      << ", \"window_blocks\": " << r.diagnostics.window_blocks
      << ", \"gather_blocks\": " << r.diagnostics.gather_blocks
      << ", \"consecutive_blocks\": " << r.diagnostics.consecutive_blocks << "}"
      << (i + 1 < rs.size() ? "," : "") << "\n";
  }
  o << "  ]\n}\n";
  return o.str();
}

std::string fixed(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

void print_table(const std::vector<dpems::hev::StudyResult>& rs) {
  std::printf("\n%-10s %-9s %13s %7s %9s %8s %7s %8s %7s %7s %8s\n", "study", "status",
              "fuel L/100km", "paper", "fuel kg", "SOC_N", "peak C", "paper", "final C", "paper",
              "wall s");
  for (const auto& r : rs) {
    const char* pf = r.study == "A" ? "4.3" : (r.study == "C" ? "5.1" : "");
    const char* pp = r.study == "B" ? "57.2" : "";
    const char* pn = r.study == "C" ? "25.45" : "";
    std::printf("%-10s %-9s %13s %7s %9s %8s %7s %8s %7s %7s %8.2f\n", r.study.c_str(),
                r.status == dpems::Status::optimal ? "ok" : dpems::to_string(r.status),
                fixed(r.fuel_l_per_100km, 3).c_str(), pf, fixed(r.fuel_kg, 4).c_str(),
                fixed(r.final_soc, 4).c_str(), fixed(r.peak_temp_C, 2).c_str(), pp,
                fixed(r.final_temp_C, 2).c_str(), pn, r.wall_s);
  }
  std::printf("\nfuel density %.3f kg/L (assumed); paper figures from its Section V.\n",
              rs.empty() ? 0.745 : rs[0].fuel_density_kg_per_l);
}

// gnuplot script for the paper's Figs. 5-10; writes <name>.png/.svg.part, renamed afterwards.
std::string plot_script(const std::vector<dpems::hev::StudyResult>& rs,
                        const dpems::hev::StudySettings& st, const std::string& term,
                        const std::string& ext) {
  auto has = [&](const std::string& s) {
    for (const auto& r : rs)
      if (r.study == s && r.column("soc")) return true;
    return false;
  };
  std::ostringstream g;
  g << "set datafile separator ','\nset datafile missing ''\nset grid\nset key outside top center "
       "horizontal\n";
  g << "set terminal " << term << "\n";
  const std::string first = has("A") ? "A" : (has("C") ? "C" : "B");
  g << "set output 'cycle." << ext << ".part'\nset multiplot layout 2,1 title 'Drive cycle'\n"
    << "set ylabel 'speed [km/h]'\nplot 'study_" << first
    << ".csv' using 'time_s':(column('speed_mps')*3.6) with lines lw 1.5 title 'speed'\n"
    << "set xlabel 'time [s]'\nset ylabel 'gear'\nset yrange [0:7]\nplot 'study_" << first
    << ".csv' using 'time_s':'gear' with steps lw 1.5 title 'gear'\nunset multiplot\n"
       "set yrange [*:*]\n";
  g << "set output 'soc." << ext << ".part'\nset title 'Battery SOC (paper Figs. 6 and 9)'\n"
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
  g << "set output 'split." << ext
    << ".part'\nset multiplot layout 2,1 title 'Torque split (paper Fig. 7)'\n"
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
    << "'' using 'time_s':(-column('brake_torque_Nm')) with steps title 'brake'\nunset multiplot\n";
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

void make_plots(phev::OutputDir& out, const std::vector<dpems::hev::StudyResult>& rs,
                const dpems::hev::StudySettings& st, bool quiet) {
  if (std::system("command -v gnuplot > /dev/null 2>&1") != 0) {
    std::fprintf(stderr,
                 "phev_study: gnuplot not found; no plots (the CSV and JSON results are "
                 "complete). Install it with: apt-get install gnuplot-nox\n");
    return;
  }
  const std::string script = plot_script(rs, st, "pngcairo size 1000,600 font ',10'", "png") +
                             plot_script(rs, st, "svg size 1000,600 dynamic font ',10'", "svg");
  out.write("plots.gp", script);
  const std::string cmd = "cd '" + out.path().string() + "' && gnuplot plots.gp > plots.log 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "phev_study: gnuplot failed; see %s/plots.log\n",
                 out.path().string().c_str());
    return;
  }
  for (const char* name : {"cycle", "soc", "split", "temperature"})
    for (const char* ext : {"png", "svg"}) {
      const std::string f = std::string(name) + "." + ext;
      if (std::filesystem::exists(out.path() / (f + ".part"))) out.adopt_from(f + ".part", f);
    }
  std::error_code ec;
  std::filesystem::remove(out.path() / "plots.log", ec);
  if (!quiet)
    std::fprintf(stderr, "plots: cycle, soc, split, temperature (.png, .svg) in %s\n",
                 out.path().string().c_str());
}

}  // namespace

int main(int argc, char** argv) {
  try {
    Args a = parse(argc, argv);
    std::signal(SIGINT, on_sigint);
    a.st.options.cancel = &g_interrupted;
    phev::OutputDir out(a.out, a.force);

    // Check every file this run will write before the first solve starts.
    {
      std::vector<std::string> planned{"summary.json"};
      const bool all = a.study == "all";
      if (all || a.study == "A" || a.study == "B") planned.push_back("study_A.csv");
      if (all || a.study == "B") planned.push_back("study_B.csv");
      if (all || a.study == "C") {
        if (a.battery != "temp-dependent") planned.push_back("study_C.csv");
        if (a.battery != "reference") planned.push_back("study_C-coupled.csv");
      }
      if (a.plots) {
        planned.push_back("plots.gp");
        for (const char* n : {"cycle", "soc", "split", "temperature"})
          for (const char* e : {".png", ".svg"}) planned.push_back(std::string(n) + e);
      }
      for (const auto& f : planned) out.claim(f);
    }

    const auto hev = dpems::hev::ParallelHev::load(a.data_dir);
    dpems::hev::DriveCycle cyc = dpems::hev::load_cycle(a.cycle);
    if (!cyc.has_gears && !a.st.gear_control) dpems::hev::ShiftRule{}.apply(cyc);

    std::string current;
    auto t_solve = std::chrono::steady_clock::now();
    // Progress on stderr for solves longer than a second: a line updated in place on a
    // terminal (at most 4 times a second), one closing line otherwise.
    const bool tty = ::isatty(2) != 0;
    double last_shown = 0.0;
    if (!a.quiet)
      a.st.options.progress = [&](std::size_t done, std::size_t total) {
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
    };

    std::vector<dpems::hev::StudyResult> rs;
    const bool wantA = a.study == "all" || a.study == "A" || a.study == "B";
    if (wantA) {
      begin("A");
      rs.push_back(dpems::hev::run_study_a(hev, cyc, a.st));
    }
    if (a.study == "all" || a.study == "B")
      rs.push_back(dpems::hev::run_study_b(hev, cyc, a.st, rs[0]));
    if (a.study == "all" || a.study == "C") {
      if (a.battery != "temp-dependent") {
        begin("C");
        auto st = a.st;
        st.coupled_battery = false;
        rs.push_back(dpems::hev::run_study_c(hev, cyc, st));
      }
      if (a.battery != "reference") {
        begin("C-coupled");
        auto st = a.st;
        st.coupled_battery = true;
        rs.push_back(dpems::hev::run_study_c(hev, cyc, st));
      }
    }
    for (const auto& r : rs)
      if (!r.columns.empty()) out.write("study_" + r.study + ".csv", csv_of(r));
    const std::string js = json_of(rs, a, cyc);
    out.write("summary.json", js);
    if (!a.quiet) {
      std::printf("dpems %s — reference parallel HEV on %s (%zu stages, %.1f m)\n", dpems::version,
                  cyc.name.c_str(), cyc.size(), cyc.distance_m());
      print_table(rs);
      std::printf("results in %s/ (study_*.csv, summary.json)\n", out.path().string().c_str());
    }
    if (a.plots) make_plots(out, rs, a.st, a.quiet);
    if (a.json) std::cout << js;
    for (const auto& r : rs)
      if (r.status != dpems::Status::optimal) {
        std::fprintf(stderr, "phev_study: study %s ended with status %s: %s\n", r.study.c_str(),
                     dpems::to_string(r.status), r.message.c_str());
        return 3;
      }
    return 0;
  } catch (const dpems::Cancelled&) {
    std::fprintf(stderr, "\nphev_study: interrupted; no partial results were written\n");
    return 130;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
