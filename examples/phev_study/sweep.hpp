#pragma once
// `phev_study sweep SWEEP.json --out DIR [--shard I/N] [--merge] [--jobs N] [--no-plots]
// [--quiet]` (docs/sweeps.md): a sizing sweep, i.e. the studies of phev_study on every
// combination of variations of a vehicle file and every cycle, in parallel on the local cores,
// shardable under a scheduler (Slurm job arrays, GNU parallel, indexed jobs).
//
// Phases: the sweep file and every case checked (each varied vehicle parsed, every study's
// settings checked) before any solve; the cases of this shard whose result is missing solved,
// one solve per core; each result written atomically to DIR/cases/<key>.json, where the key
// hashes the case's full inputs; with --merge, one table DIR/sweep.csv and plots of fuel against
// each varied parameter, swapped in as a result set (output.hpp).

#include <fcntl.h>
#include <sched.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <dpems/hev/csv.hpp>
#include <dpems/hev/mat.hpp>
#include <dpems/hev/vehicle_file.hpp>
#include <dpems/version.hpp>

#include "args.hpp"
#include "output.hpp"
#include "pipeline.hpp"
#include "runtime.hpp"
#include "studies.hpp"

namespace phev::sweep {

using ojson = nlohmann::ordered_json;  // the sweep file: the order of "vary" is kept
using json = nlohmann::json;           // vehicles: sorted keys, the canonical form of the hash

inline const char* usage =
    "usage: phev_study sweep SWEEP.json --out DIR [--shard I/N] [--merge] [--jobs N]\n"
    "                        [--no-plots] [--quiet]\n"
    "Runs the studies of a sweep file (docs/sweeps.md) on every case: each combination of the\n"
    "variations of a vehicle file and each cycle. Results go to DIR/cases/<key>.json, the key a\n"
    "hash of the case's inputs: a rerun skips what is done, an interrupted sweep resumes.\n"
    "  --out DIR      result folder (shared by all shards)\n"
    "  --shard I/N    solve only shard I of N (1 <= I <= N), a fixed partition of the cases;\n"
    "                 default: SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT when set, else all\n"
    "  --merge        afterwards, write DIR/sweep.csv (one row per case and study) and plots of\n"
    "                 fuel against each varied parameter (needs every case's result)\n"
    "  --jobs N       solves at a time (default: the cores this process may use)\n"
    "  --no-plots     --merge without plots\n"
    "  --quiet        no progress bar\n"
    "exit status: 0 done, 2 bad input or output folder, 5 --merge with cases missing,\n"
    "130/143/129 interrupted by SIGINT/SIGTERM/SIGHUP (finished cases are kept).\n";

// ---- hashing -------------------------------------------------------------------------------

/// FNV-1a with 128 bits (Fowler/Noll/Vo; offset basis 0x6c62272e07bb014262b821756295c58d,
/// prime 2^88 + 0x13b) over a byte string; shown as 32 hex digits.
class Fnv1a128 {
 public:
  void add(std::string_view bytes) {
    for (unsigned char c : bytes) {
      h_ ^= c;
      h_ *= prime();
    }
  }
  /// A field: its length, then its bytes (so that no two sequences of fields hash alike by
  /// concatenation).
  void field(std::string_view bytes) {
    add(std::to_string(bytes.size()));
    add(":");
    add(bytes);
  }
  std::string hex() const {
    char b[33];
    std::snprintf(b, sizeof b, "%016llx%016llx", static_cast<unsigned long long>(h_ >> 64),
                  static_cast<unsigned long long>(h_ & ~std::uint64_t{0}));
    return b;
  }

 private:
  __extension__ typedef unsigned __int128 u128;
  static u128 prime() { return (u128{1} << 88) | 0x13b; }
  u128 h_ = (u128{0x6c62272e07bb0142ULL} << 64) | 0x62b821756295c58dULL;
};

// ---- the sweep file ------------------------------------------------------------------------

/// One case: a variation point on one cycle.
struct Case {
  std::size_t index = 0;
  std::size_t point = 0;  ///< index of the variation point
  std::size_t cycle = 0;  ///< index into Sweep::cycles
  std::string key;        ///< hash of the full inputs (docs/sweeps.md)
};

struct Sweep {
  std::string path;                              ///< the sweep file
  std::string name;                              ///< "name" (may be empty)
  std::string vehicle_path;                      ///< base vehicle file (resolved)
  json vehicle;                                  ///< its JSON
  std::vector<std::string> cycles, cycle_paths;  ///< as written / resolved
  std::vector<std::string> settings_args;        ///< phev_study options of "settings"
  std::string study = "A";
  std::vector<std::string> columns;  ///< the varied JSON paths, in order
  /// per variation point: JSON path -> value (a path of `columns` may be absent in a case of
  /// an explicit list)
  std::vector<std::vector<std::pair<std::string, json>>> points;
  std::vector<Case> cases;
};

[[noreturn]] inline void fail(const std::string& where, const std::string& expected,
                              const std::string& got, const std::string& hint) {
  throw dpems::InvalidInput("phev_study sweep: " + where + ": expected " + expected + ", got " +
                            got + ". Hint: " + (hint.empty() ? "" : hint + "; ") +
                            "see docs/sweeps.md");
}

inline std::string shown(const ojson& j) {
  return dpems::hev::detail::shown(j.dump(-1, ' ', false, ojson::error_handler_t::replace));
}

inline std::string resolve(const std::string& dir, const std::string& p) {
  if (p.empty() || p[0] == '/' || dir.empty()) return p;
  return dir + "/" + p;
}

inline std::string dir_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? "" : path.substr(0, slash);
}

/// Checks that `j` at `where` is an object whose keys are all in `allowed`.
inline void known_keys(const ojson& j, const std::string& where,
                       const std::vector<std::string>& allowed) {
  if (!j.is_object()) fail(where, "an object", shown(j), "");
  for (const auto& [k, v] : j.items()) {
    (void)v;
    if (std::find(allowed.begin(), allowed.end(), k) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      fail(where + "/" + k, "a known key (" + list + ")", "'" + k + "'",
           "check the spelling; unknown keys are errors so that a typo is never ignored");
    }
  }
}

inline std::string text_of(const ojson& j, const std::string& where, const std::string& what) {
  if (!j.is_string() || j.get<std::string>().empty()) fail(where, what, shown(j), "");
  const std::string s = j.get<std::string>();
  for (unsigned char c : s)
    if (c < 0x20) fail(where, what + " without control characters", shown(j), "");
  return s;
}

/// "settings": phev_study options without the leading "--" (docs/sweeps.md), as arguments.
inline std::vector<std::string> settings_args(const ojson& s, const std::string& where) {
  known_keys(
      s, where,
      {"soc-points", "temp-points", "control-points", "soc0", "temp0", "soc-final", "temp-final",
       "final-state", "infeasible-cost", "forward", "gear-control", "battery"});
  std::vector<std::string> args;
  for (const auto& [k, v] : s.items()) {
    const std::string w = where + "/" + k;
    if (k == "gear-control") {
      if (!v.is_boolean()) fail(w, "true or false", shown(v), "");
      if (v.get<bool>()) args.push_back("--gear-control");
      continue;
    }
    std::string value;
    if (k == "soc-final" || k == "temp-final") {
      if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number())
        fail(w, "[LO, HI], two numbers", shown(v), "");
      value = v[0].dump() + "," + v[1].dump();
    } else if (v.is_number()) {
      value = v.dump();
    } else if (v.is_string()) {
      value = v.get<std::string>();
    } else {
      fail(w, "a number or a text", shown(v), "");
    }
    args.push_back("--" + k);
    args.push_back(value);
  }
  return args;
}

/// Values of one variation: a list, or a range {"from", "to", "step"} / {"from", "to", "count"}.
/// A whole number written as 4.0 the same as 4: the key hashes the vehicle's JSON text, and a
/// trial's [4, 4.0] were solved twice as two inputs.
inline json canonical(json x) {
  if (x.is_number_float()) {
    const double d = x.get<double>();
    if (d == std::floor(d) && std::abs(d) < 1e15) return json(static_cast<std::int64_t>(d));
  }
  return x;
}

inline std::vector<json> variation_values(const ojson& v, const std::string& where) {
  std::vector<json> out;
  if (v.is_array()) {
    if (v.empty()) fail(where, "a non-empty list of values", "[]", "");
    for (const auto& x : v) out.push_back(canonical(json::parse(x.dump())));
    return out;
  }
  if (!v.is_object())
    fail(where, "a list of values, or a range {\"from\", \"to\", \"step\" or \"count\"}", shown(v),
         "");
  known_keys(v, where, {"from", "to", "step", "count"});
  for (const char* k : {"from", "to"})
    if (!v.contains(k) || !v[k].is_number())
      fail(where + "/" + k, "a number", v.contains(k) ? shown(v[k]) : "nothing", "");
  const double from = v["from"].get<double>(), to = v["to"].get<double>();
  if (!(from <= to)) fail(where, "\"from\" <= \"to\"", shown(v), "");
  if (v.contains("step") == v.contains("count"))
    fail(where, "either \"step\" or \"count\"", shown(v), "");
  std::size_t n = 0;
  double step = 0;
  if (v.contains("step")) {
    if (!v["step"].is_number() || !(v["step"].get<double>() > 0))
      fail(where + "/step", "a number > 0", shown(v["step"]), "");
    step = v["step"].get<double>();
    const double k = std::floor((to - from) / step * (1 + 1e-12) + 1e-9);
    if (!(k < 1e6)) fail(where, "at most 1000000 values", shown(v), "use a larger step");
    n = static_cast<std::size_t>(k) + 1;
  } else {
    if (!v["count"].is_number_unsigned() || v["count"].get<std::uint64_t>() < 1 ||
        v["count"].get<std::uint64_t>() > 1000000)
      fail(where + "/count", "a whole number from 1 to 1000000", shown(v["count"]), "");
    n = static_cast<std::size_t>(v["count"].get<std::uint64_t>());
    if (n == 1 && from != to) fail(where, "\"from\" == \"to\" with count 1", shown(v), "");
    step = n > 1 ? (to - from) / static_cast<double>(n - 1) : 0;
  }
  for (std::size_t i = 0; i < n; ++i) {
    // from + i step (not a running sum), rounded to 12 significant digits: 0.1 steps give
    // 0.3, not 0.30000000000000004
    const double x = i + 1 == n && v.contains("count") ? to : from + static_cast<double>(i) * step;
    char b[32];
    std::snprintf(b, sizeof b, "%.12g", x);
    out.push_back(canonical(json(std::strtod(b, nullptr))));
  }
  return out;
}

/// Checks a JSON path of the vehicle file: a JSON pointer whose parent exists (an object, or
/// an array with the index present).
inline json::json_pointer vehicle_path(const std::string& p, const std::string& where,
                                       const Sweep& sw) {
  if (p.empty() || p[0] != '/')
    fail(where, "a JSON path of the vehicle file such as /battery/capacity_Ah",
         "'" + dpems::hev::detail::shown(p) + "'", "a path starts with '/'");
  for (unsigned char c : p)
    if (c < 0x20 || c == ',' || c == '"' || c == '\'')
      fail(where, "a JSON path without commas, quotes or control characters",
           "'" + dpems::hev::detail::shown(p) + "'", "");
  json::json_pointer ptr;
  try {
    ptr = json::json_pointer(p);
  } catch (const json::exception& e) {
    fail(where, "a JSON pointer (RFC 6901)", "'" + dpems::hev::detail::shown(p) + "'",
         dpems::hev::detail::json_error_text(e));
  }
  const json::json_pointer parent = ptr.parent_pointer();
  if (!sw.vehicle.contains(parent) ||
      !(sw.vehicle.at(parent).is_object() || sw.vehicle.at(parent).is_array()))
    fail(where, "a path whose parent " + parent.to_string() + " is an object of " + sw.vehicle_path,
         "'" + p + "'", "check the vehicle file's keys (docs/vehicle-files.md)");
  if (sw.vehicle.at(parent).is_array() && !sw.vehicle.contains(ptr))
    fail(where, "an element of the array " + parent.to_string() + " of " + sw.vehicle_path,
         "'" + p + "'", "an index within the array");
  return ptr;
}

/// Reads and checks a sweep file (not yet the cases: see `prepare`).
inline Sweep read_sweep(const std::string& path) {
  Sweep sw;
  sw.path = path;
  const std::string text = dpems::hev::read_text_file(path, std::size_t{16} << 20);
  if (const char* blank = dpems::hev::detail::blank_file(text))
    fail(path, "a JSON document (the sweep's keys)", blank,
         std::string(dpems::hev::detail::blank_file_hint) +
             "; start from data/sweeps/capacity-x-final-drive.json");
  ojson j;
  try {
    j = dpems::hev::detail::parse_json_unique_keys<ojson>(text, path);
  } catch (const ojson::exception& e) {
    fail(path, "a JSON document", dpems::hev::detail::json_error_text(e),
         dpems::hev::detail::json_error_hint(e));
  }
  known_keys(j, path,
             {"format", "version", "name", "description", "vehicle", "cycles", "study", "settings",
              "vary", "cases"});
  if (!j.contains("format") || j["format"] != "dpems-sweep")
    fail(path + ": /format", "\"dpems-sweep\"",
         j.contains("format") ? shown(j["format"]) : "nothing", "is this a sweep file?");
  if (!j.contains("version") || j["version"] != 1)
    fail(path + ": /version", "1", j.contains("version") ? shown(j["version"]) : "nothing",
         "this dpems reads version 1 of the sweep format");
  if (j.contains("name")) sw.name = text_of(j["name"], path + ": /name", "a text");
  if (j.contains("description")) (void)text_of(j["description"], path + ": /description", "a text");
  const std::string dir = dir_of(path);
  if (!j.contains("vehicle")) fail(path + ": /vehicle", "the base vehicle file", "nothing", "");
  sw.vehicle_path = resolve(dir, text_of(j["vehicle"], path + ": /vehicle", "a file path"));
  {
    std::error_code ec;
    if (!std::filesystem::exists(sw.vehicle_path, ec))
      fail(
          path + ": /vehicle", "an existing vehicle file",
          "'" + j["vehicle"].get<std::string>() + "', which is not there (" + sw.vehicle_path + ")",
          "a sweep's relative paths are relative to the sweep file's folder" +
              (dir.empty() ? std::string() : " (" + dir + ")") + ", not the working directory");
  }
  try {
    sw.vehicle = dpems::hev::detail::parse_json_unique_keys<json>(
        dpems::hev::read_text_file(sw.vehicle_path, std::size_t{16} << 20), sw.vehicle_path);
  } catch (const json::exception& e) {
    fail(sw.vehicle_path, "a JSON vehicle file", dpems::hev::detail::json_error_text(e),
         dpems::hev::detail::json_error_hint(e));
  }
  if (!j.contains("cycles") || !j["cycles"].is_array() || j["cycles"].empty())
    fail(path + ": /cycles", "a non-empty list of cycle files",
         j.contains("cycles") ? shown(j["cycles"]) : "nothing", "");
  for (std::size_t i = 0; i < j["cycles"].size(); ++i) {
    const std::string c =
        text_of(j["cycles"][i], path + ": /cycles/" + std::to_string(i), "a cycle file path");
    if (ends_with(c, ".mat") || ends_with(c, ".MAT"))
      fail(path + ": /cycles/" + std::to_string(i), "a CSV cycle", "'" + c + "'",
           "a sweep reads CSV cycles (data/cycles): write the .mat cycle as a CSV speed trace, "
           "header time_s,speed_mps (docs/hev.md), e.g. in MATLAB writetable(table(t, v, "
           "'VariableNames', {'time_s', 'speed_mps'}), 'cycle.csv')");
    sw.cycles.push_back(c);
    sw.cycle_paths.push_back(resolve(dir, c));
    // (the reader's own hint says paths are relative to the working directory: a sweep's are
    // relative to the sweep file)
    std::error_code ec;
    if (!std::filesystem::exists(sw.cycle_paths.back(), ec))
      fail(path + ": /cycles/" + std::to_string(i), "an existing cycle file",
           "'" + c + "', which is not there (" + sw.cycle_paths.back() + ")",
           "a sweep's relative paths are relative to the sweep file's folder" +
               (dir.empty() ? std::string() : " (" + dir + ")") + ", not the working directory");
  }
  if (j.contains("study")) {
    sw.study = text_of(j["study"], path + ": /study", "A, B, C or all");
    if (sw.study != "A" && sw.study != "B" && sw.study != "C" && sw.study != "all")
      fail(path + ": /study", "A, B, C or all", shown(j["study"]), "");
  }
  if (j.contains("settings")) sw.settings_args = settings_args(j["settings"], path + ": /settings");
  if (j.contains("vary") && j.contains("cases"))
    fail(path, "either \"vary\" (a cartesian product) or \"cases\" (an explicit list)", "both", "");
  auto column = [&](const std::string& p) {
    if (std::find(sw.columns.begin(), sw.columns.end(), p) == sw.columns.end())
      sw.columns.push_back(p);
  };
  if (j.contains("vary")) {
    const ojson& v = j["vary"];
    if (!v.is_object() || v.empty())
      fail(path + ": /vary", "an object of JSON path -> values", shown(v), "");
    std::vector<std::vector<json>> axes;
    for (const auto& [p, vals] : v.items()) {
      const std::string w = path + ": /vary/" + p;
      (void)vehicle_path(p, w, sw);
      column(p);
      axes.push_back(variation_values(vals, w));
    }
    std::size_t total = 1;
    for (const auto& a : axes) {
      total *= a.size();
      if (total > 1000000)
        fail(path + ": /vary", "at most 1000000 cases", "more", "split the sweep into files");
    }
    for (std::size_t i = 0; i < total; ++i) {  // the first path varies slowest
      std::vector<std::pair<std::string, json>> pt;
      std::size_t r = i, stride = total;
      for (std::size_t a = 0; a < axes.size(); ++a) {
        stride /= axes[a].size();
        pt.emplace_back(sw.columns[a], axes[a][r / stride]);
        r %= stride;
      }
      sw.points.push_back(std::move(pt));
    }
  } else if (j.contains("cases")) {
    const ojson& c = j["cases"];
    if (!c.is_array() || c.empty())
      fail(path + ": /cases", "a non-empty list of {JSON path: value} objects", shown(c), "");
    for (std::size_t i = 0; i < c.size(); ++i) {
      const std::string w = path + ": /cases/" + std::to_string(i);
      if (!c[i].is_object()) fail(w, "an object {JSON path: value}", shown(c[i]), "");
      std::vector<std::pair<std::string, json>> pt;
      for (const auto& [p, val] : c[i].items()) {
        (void)vehicle_path(p, w + "/" + p, sw);
        column(p);
        pt.emplace_back(p, json::parse(val.dump()));
      }
      sw.points.push_back(std::move(pt));
    }
  } else {
    sw.points.emplace_back();  // the base vehicle on every cycle
  }
  if (sw.points.size() * sw.cycles.size() > 1000000)
    fail(path, "at most 1000000 cases", std::to_string(sw.points.size() * sw.cycles.size()),
         "split the sweep into files");
  for (std::size_t p = 0; p < sw.points.size(); ++p)
    for (std::size_t c = 0; c < sw.cycles.size(); ++c)
      sw.cases.push_back(Case{sw.cases.size(), p, c, ""});
  return sw;
}

/// The vehicle JSON of a variation point.
inline json varied_vehicle(const Sweep& sw, std::size_t point) {
  json v = sw.vehicle;
  for (const auto& [p, val] : sw.points[point]) v[json::json_pointer(p)] = val;
  return v;
}

/// Shows a variation point: "/battery/capacity_Ah = 6, /transmission/final_drive_ratio = 1".
inline std::string point_text(const Sweep& sw, std::size_t point) {
  std::string s;
  for (const auto& [p, val] : sw.points[point])
    s += (s.empty() ? "" : ", ") + p + " = " + val.dump();
  return s.empty() ? "the base vehicle" : s;
}

// ---- cases: inputs, key, preparation ---------------------------------------------------------

/// What a case needs to be solved, and its key.
struct Prepared {
  Args args;
  std::optional<dpems::hev::VehicleFile> vf;
  dpems::hev::DriveCycle cycle;
  std::set<std::string> files;        ///< the files the case read (its maps and cycle)
  std::vector<std::string> warnings;  ///< prepare_studies' warnings about the case's inputs
};

/// Reads files once per path (map files and cycles), for the hash; thread-safe.
class FileCache {
 public:
  std::optional<std::string> get(const std::string& path) {
    {
      const std::lock_guard<std::mutex> l(m_);
      const auto it = files_.find(path);
      if (it != files_.end()) return it->second;
    }
    std::optional<std::string> content;
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode))
      content = dpems::hev::read_text_file(path, std::size_t{256} << 20);
    const std::lock_guard<std::mutex> l(m_);
    files_[path] = content;
    return content;
  }

  /// True when `path` holds what get() read (read again now, not from the cache): a case is
  /// stored under the key of the content it was solved with.
  bool unchanged(const std::string& path) {
    const std::optional<std::string> was = get(path);
    std::optional<std::string> now;
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode)) {
      try {
        now = dpems::hev::read_text_file(path, std::size_t{256} << 20);
      } catch (const std::exception&) {
        return false;
      }
    }
    return now == was;
  }

 private:
  std::mutex m_;
  std::map<std::string, std::optional<std::string>> files_;
};

/// The settings that decide a case's result, resolved (vehicle-file values with the sweep's
/// overrides), canonical JSON.
inline std::string settings_text(const Args& a) {
  const auto& st = a.st;
  json s;
  s["study"] = a.study;
  s["battery"] = a.battery;
  s["gear_control"] = st.gear_control;
  s["soc_grid"] = {st.soc_lo, st.soc_hi, st.soc_points};
  s["temp_grid"] = {st.temp_lo_C, st.temp_hi_C, st.temp_points};
  s["control_points"] = st.control_points;
  s["initial"] = {st.soc0, st.temp0_C};
  s["soc_final"] = {st.soc_final_lo, st.soc_final_hi};
  s["temp_final"] = {st.temp_final_lo_C, st.temp_final_hi_C};
  s["fuel_density"] = st.fuel_density_kg_per_l;
  s["final_state"] =
      st.accurate_final_state ? std::string("auto") : dpems::to_string(st.options.final_state);
  s["forward"] = dpems::to_string(st.options.forward);
  s["infeasible_cost"] = st.options.infeasible_cost;
  s["target_tolerance"] = st.options.target_tolerance;
  return s.dump();
}

/// Every string of the vehicle JSON that names an existing file (relative to the vehicle
/// file's folder): the maps it refers to. Texts that are never files are skipped: the root's
/// format, name, description and architecture, and a .mat map's variable names (a trial's
/// "name": "/proc/self/status" was hashed, and stopped the sweep with "input files changed").
inline void referenced_files(const json& j, const std::string& dir, std::set<std::string>& out,
                             FileCache& cache, bool root = true) {
  if (j.is_string()) {
    const std::string p = resolve(dir, j.get<std::string>());
    if (!p.empty() && p.size() < 4096 && cache.get(p)) out.insert(p);
  } else if (j.is_object()) {
    for (const auto& [k, x] : j.items()) {
      if (k == "variables" ||
          (root && (k == "format" || k == "name" || k == "description" || k == "architecture")))
        continue;
      referenced_files(x, dir, out, cache, false);
    }
  } else if (j.is_array()) {
    for (const auto& x : j) referenced_files(x, dir, out, cache, false);
  }
}

/// The key of a case (docs/sweeps.md, "what the key covers").
inline std::string case_key(const json& vehicle, const std::string& vehicle_dir,
                            const std::string& cycle_path, const Args& a, FileCache& cache) {
  Fnv1a128 h;
  h.field("dpems-sweep-case 1");
  h.field(dpems::version);
  h.field(vehicle.dump());
  std::set<std::string> files;
  referenced_files(vehicle, vehicle_dir, files, cache);
  for (const auto& f : files) {
    // the path as the vehicle file gives it is in the JSON; here only the content counts
    h.field("file");
    h.field(*cache.get(f));
  }
  h.field("cycle");
  const auto cyc = cache.get(cycle_path);
  h.field(cyc ? *cyc : std::string());
  h.field(settings_text(a));
  return h.hex();
}

/// Parses the varied vehicle, the settings and the cycle of a case and checks every study, as
/// phev_study would before its first solve; throws InvalidInput naming the case.
inline Prepared prepare(const Sweep& sw, const Case& c, const dpems::hev::ArrayReader& mat,
                        FileCache& cache, std::string* key) {
  Prepared p;
  try {
    const json v = varied_vehicle(sw, c.point);
    p.vf = dpems::hev::parse_vehicle_file(v.dump(2), sw.vehicle_path, mat);
    std::vector<std::string> args = sw.settings_args;
    args.insert(args.end(), {"--study", sw.study, "--cycle", sw.cycle_paths[c.cycle]});
    p.args = parse_args(args, &p.vf->settings);
    apply_vehicle(p.args, *p.vf);
    p.cycle = load_study_cycle(p.args);
    prepare_studies(p.args, &*p.vf, p.vf->parallel, p.cycle, &p.warnings);
    if (key) *key = case_key(v, dir_of(sw.vehicle_path), sw.cycle_paths[c.cycle], p.args, cache);
    referenced_files(v, dir_of(sw.vehicle_path), p.files, cache);
    p.files.insert(sw.cycle_paths[c.cycle]);
  } catch (const dpems::InvalidInput& e) {
    throw dpems::InvalidInput("phev_study sweep: " + sw.path + ": case " + std::to_string(c.index) +
                              " (" + point_text(sw, c.point) + ", cycle " + sw.cycles[c.cycle] +
                              "): " + e.what());
  }
  return p;
}

// ---- result files ------------------------------------------------------------------------

inline json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

/// The checksum of a case result: FNV-1a 128 over its compact JSON without the checksum (keys
/// sorted, numbers round-tripped: a parsed result gives the bytes it was written from).
inline std::string result_checksum(json j) {
  j.erase("checksum");
  Fnv1a128 h;
  h.field("dpems-sweep-case-checksum 1");
  h.field(j.dump(-1, ' ', false, json::error_handler_t::replace));
  return h.hex();
}

/// A case's result file: `warnings`, those about its inputs; each study's own after its solve.
inline std::string result_text(const Sweep& sw, const Case& c,
                               const std::vector<dpems::hev::StudyResult>& rs,
                               const std::vector<std::string>& warnings,
                               const dpems::hev::StudySettings& st) {
  json j;
  j["format"] = "dpems-sweep-case";
  j["version"] = 1;
  j["key"] = c.key;
  j["dpems_version"] = dpems::version;
  j["cycle"] = sw.cycles[c.cycle];
  json varied = json::object();
  for (const auto& [p, val] : sw.points[c.point]) varied[p] = val;
  j["varied"] = varied;
  json studies = json::array();
  for (const auto& r : rs)
    studies.push_back({{"study", r.study},
                       {"status", dpems::to_string(r.status)},
                       {"message", r.message},
                       {"fuel_kg", num(r.fuel_kg)},
                       {"fuel_l_per_100km", num(r.fuel_l_per_100km)},
                       {"final_soc", num(r.final_soc)},
                       {"final_temp_c", num(r.final_temp_C)},
                       {"peak_temp_c", num(r.peak_temp_C)},
                       {"wall_s", num(r.wall_s)},
                       {"threads", r.diagnostics.threads},
                       {"warnings", dpems::hev::detail::solve_warnings(r, st)}});
  j["studies"] = studies;
  j["warnings"] = warnings;
  j["vehicle"] = varied_vehicle(sw, c.point);
  j["checksum"] = result_checksum(j);
  return j.dump(1, ' ', false, json::error_handler_t::replace) + "\n";
}

/// Writes `content` to dir/name atomically: a temporary file of this process and thread
/// (O_EXCL), fsync, then a rename that never replaces a file. Returns false when the file
/// already existed (another shard wrote the same result; the temporary file is removed).
inline bool write_atomically(int dirfd, const std::string& shown_dir, const std::string& name,
                             const std::string& content) {
  static std::atomic<unsigned> serial{0};
  const std::string tmp = "." + name + "." + std::to_string(::getpid()) + "-" +
                          std::to_string(serial.fetch_add(1)) + ".tmp";
  auto fail_io = [&](int e) {
    ::unlinkat(dirfd, tmp.c_str(), 0);
    const bool perm = e == EACCES || e == EPERM || e == EROFS;
    throw OutputError("phev_study sweep: cannot write " + shown_dir + "/" + name +
                      ": expected a writable folder with free space, got: " + std::strerror(e) +
                      (perm ? ". Hint: make the folder writable (chmod u+w), or choose another "
                              "--out, then rerun the same command (it resumes)"
                            : ". Hint: free space, then rerun the same command (it resumes)"));
  };
  const int fd =
      ::openat(dirfd, tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (fd < 0) fail_io(errno);
  if (const int e = detail::write_synced_and_close(fd, content)) fail_io(e);
  const int e = detail::rename_noreplace(dirfd, tmp, dirfd, name);
  if (e == EEXIST) {
    ::unlinkat(dirfd, tmp.c_str(), 0);
    return false;
  }
  if (e) fail_io(e);
  return true;
}

/// A result file of a case, or nothing when it does not exist; throws OutputError for a file
/// there that is not a result of this key (never overwritten).
inline std::optional<json> read_result(const std::filesystem::path& cases, const std::string& key) {
  const std::string p = (cases / (key + ".json")).string();
  struct stat st {};
  if (::lstat(p.c_str(), &st) != 0) return std::nullopt;
  std::optional<json> j;
  if (S_ISREG(st.st_mode) && st.st_size < (16 << 20)) {
    std::string text;
    try {
      text = dpems::hev::read_text_file(p, std::size_t{16} << 20);
    } catch (const dpems::InvalidInput& e) {
      // a result that cannot be read (permissions, the open-file limit) is not "another file":
      // a trial was told to move its valid results away
      std::string what = e.what();
      if (what.rfind("dpems: ", 0) == 0) what.erase(0, 7);
      throw OutputError("phev_study sweep: a case result: " + what + "; it was not changed");
    }
    try {
      j = json::parse(text);
    } catch (const std::exception&) {
      j.reset();
    }
  }
  if (!j || !j->is_object() || j->value("format", "") != "dpems-sweep-case" ||
      j->value("key", "") != key || !j->contains("studies") || !(*j)["studies"].is_array())
    throw OutputError("phev_study sweep: " + p +
                      ": expected the result of a case written by phev_study sweep (key " + key +
                      "), got another file. Hint: move it away (the sweep never overwrites a "
                      "file), then rerun");
  // a result edited by hand would be merged as it is (a trial's fuel_kg 9.63 beside its
  // 5.12 L/100 km); results of before the checksum have none
  if (j->contains("checksum") &&
      (!(*j)["checksum"].is_string() || (*j)["checksum"].get<std::string>() != result_checksum(*j)))
    throw OutputError("phev_study sweep: " + p +
                      ": expected the result of a case as phev_study sweep wrote it (key " + key +
                      "), got one changed since (its checksum differs). Hint: move it away or "
                      "delete it, then rerun: the sweep solves the case again");
  return j;
}

// ---- the command line ---------------------------------------------------------------------

struct SweepArgs {
  std::string file, out;
  std::size_t shard = 1, shards = 1;
  std::string shard_source;  ///< how the shard was chosen, for the message
  bool merge = false, plots = true, quiet = false, help = false;
  std::size_t jobs = 0;  ///< 0 = the cores this process may use
};

inline std::size_t usable_cores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (::sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0)
    return static_cast<std::size_t>(CPU_COUNT(&set));
  const unsigned n = std::thread::hardware_concurrency();
  return n ? n : 1;
}

[[noreturn]] inline void bad(const std::string& opt, const std::string& expected,
                             const std::string& got, const std::string& hint = "") {
  throw dpems::InvalidInput("phev_study sweep: " + opt + ": expected " + expected + ", got '" +
                            dpems::hev::detail::shown(got) + "'. Hint: " +
                            (hint.empty() ? "" : hint + "; ") + "see phev_study sweep --help");
}

/// I/N with 1 <= I <= N.
inline std::pair<std::size_t, std::size_t> shard_of(const std::string& opt, const std::string& s) {
  const auto slash = s.find('/');
  if (slash == std::string::npos) bad(opt, "I/N (shard I of N, 1 <= I <= N)", s);
  // (a zero here, as sweep's own error: to_count's would name phev_study's options)
  const auto zero = [](const std::string& t) {
    return !t.empty() && t.find_first_not_of('0') == std::string::npos;
  };
  // (each part a whole number, checked here: to_count's error named one part only, 'b' of
  // 'a/b', and phev_study's --help)
  const auto whole = [](const std::string& t) {
    return !t.empty() && t.size() <= 7 && t.find_first_not_of("0123456789") == std::string::npos;
  };
  const std::string si = s.substr(0, slash), sn = s.substr(slash + 1);
  if (zero(si) || zero(sn) || !whole(si) || !whole(sn))
    bad(opt, "I/N (shard I of N, 1 <= I <= N)", s);
  const std::size_t n = std::stoul(sn), i = std::stoul(si);
  if (i > n) bad(opt, "I/N with I <= N", s);
  return {i, n};
}

inline SweepArgs parse_sweep_args(int argc, char** argv) {
  SweepArgs a;
  std::string shard;
  for (int i = 0; i < argc; ++i) {
    const std::string s = argv[i];
    auto value = [&](const char* what) {
      if (i + 1 >= argc || std::string(argv[i + 1]).rfind("--", 0) == 0)
        bad(s, what, i + 1 < argc ? argv[i + 1] : "nothing", "give " + s + " its value");
      return std::string(argv[++i]);
    };
    if (s == "--help" || s == "-h") {
      a.help = true;
      return a;
    } else if (s == "--out") {
      a.out = value("a folder path");
      detail::check_path("--out", a.out, "a folder path");
    } else if (s == "--shard") {
      shard = value("I/N");
    } else if (s == "--jobs") {
      a.jobs = detail::to_count("--jobs", value("a whole number"), 1, 1024);
    } else if (s == "--merge") {
      a.merge = true;
    } else if (s == "--no-plots") {
      a.plots = false;
    } else if (s == "--quiet") {
      a.quiet = true;
    } else if (s.rfind("-", 0) == 0 || !a.file.empty()) {
      bad("argument", "SWEEP.json once and the options of phev_study sweep --help", s);
    } else {
      a.file = s;
    }
  }
  if (a.file.empty())
    bad("SWEEP.json", "a sweep file", "nothing", "phev_study sweep FILE --out DIR");
  if (a.out.empty()) bad("--out", "a result folder", "nothing", "phev_study sweep FILE --out DIR");
  if (!shard.empty()) {
    std::tie(a.shard, a.shards) = shard_of("--shard", shard);
    a.shard_source = "--shard";
  } else if (const char* id = std::getenv("SLURM_ARRAY_TASK_ID")) {
    const char* count = std::getenv("SLURM_ARRAY_TASK_COUNT");
    const char* min = std::getenv("SLURM_ARRAY_TASK_MIN");
    const char* step = std::getenv("SLURM_ARRAY_TASK_STEP");
    if (!count)
      bad("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT beside it", "no SLURM_ARRAY_TASK_COUNT",
          "pass --shard I/N");
    const std::size_t n = detail::to_count("SLURM_ARRAY_TASK_COUNT", count, 1, 1000000);
    const std::size_t t = detail::to_count("SLURM_ARRAY_TASK_ID", id, 0, 10000000);
    const std::size_t lo = min ? detail::to_count("SLURM_ARRAY_TASK_MIN", min, 0, 10000000) : 0;
    const std::size_t st = step ? detail::to_count("SLURM_ARRAY_TASK_STEP", step, 1, 10000000) : 1;
    if (t < lo || (t - lo) % st != 0 || (t - lo) / st >= n)
      bad("SLURM_ARRAY_TASK_ID", "a task of the array (MIN + k STEP, k < COUNT)", id,
          "pass --shard I/N");
    a.shard = (t - lo) / st + 1;
    a.shards = n;
    a.shard_source = "SLURM_ARRAY_TASK_ID=" + std::string(id) +
                     " of SLURM_ARRAY_TASK_COUNT=" + std::string(count) +
                     (min ? ", MIN=" + std::string(min) : "");
  }
  return a;
}

// ---- the merged table and plots -------------------------------------------------------------

inline std::string csv_cell(const json& v) {
  if (v.is_null()) return "";
  std::string s;
  if (v.is_number_float())
    s = fmt(v.get<double>());
  else if (v.is_string())
    s = v.get<std::string>();
  else
    s = v.dump();
  if (s.find_first_of(",\"\n") != std::string::npos) {
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
  }
  return s;
}

/// A text the plots compare that gnuplot's CSV reading would split (a comma, a quote, a line
/// break: sweep.csv quotes it, gnuplot does not read quotes), named; "" when there is none. A
/// trial's cycle hw,fet.csv was missing from the plots while their key listed it.
inline std::string plot_blocker(const Sweep& sw) {
  const auto bad = [](const std::string& t) {
    return t.find_first_of(",\"\n\r") != std::string::npos;
  };
  for (const auto& c : sw.cycles)
    if (bad(c)) return "the cycle name '" + c + "'";
  for (const auto& pt : sw.points)
    for (const auto& [path, v] : pt) {
      const std::string t = v.is_string() ? v.get<std::string>() : v.dump();
      if (bad(t)) return "the value '" + t + "' of " + path;
    }
  return "";
}

/// The warnings of a row of sweep.csv: the case's about its inputs, then the study's own, " | "
/// between them ("" for results written before sweeps kept them).
inline std::string row_warnings(const json& result, const json& study) {
  std::string out;
  for (const json* w : {&result, &study})
    if (w->contains("warnings") && (*w)["warnings"].is_array())
      for (const auto& t : (*w)["warnings"])
        if (t.is_string()) {
          if (!out.empty()) out.append(" | ");
          out.append(t.get<std::string>());
        }
  return out;
}

/// sweep.csv: one row per case and study; wall_s last.
inline std::string table_text(const Sweep& sw, const std::vector<json>& results) {
  std::ostringstream o;
  o << "case,cycle";
  for (const auto& c : sw.columns) o << "," << c;
  o << ",study,status,fuel_kg,fuel_l_per_100km,final_soc,final_temp_c,peak_temp_c,warnings,key,"
       "wall_s\n";
  for (const auto& c : sw.cases) {
    const json& r = results[c.index];
    for (const auto& s : r["studies"]) {
      o << c.index << "," << csv_cell(sw.cycles[c.cycle]);
      for (const auto& col : sw.columns) {
        json v;
        for (const auto& [p, val] : sw.points[c.point])
          if (p == col) v = val;
        o << "," << csv_cell(v);
      }
      o << "," << csv_cell(s.value("study", "")) << "," << csv_cell(s.value("status", ""));
      for (const char* k :
           {"fuel_kg", "fuel_l_per_100km", "final_soc", "final_temp_c", "peak_temp_c"})
        o << "," << (s.contains(k) && s[k].is_number() ? fmt(s[k].get<double>()) : "");
      o << "," << csv_cell(row_warnings(r, s));
      o << "," << c.key << ","
        << (s.contains("wall_s") && s["wall_s"].is_number() ? fmt(s["wall_s"].get<double>()) : "")
        << "\n";
    }
  }
  return o.str();
}

/// gnuplot single-quoted string ('' is a quote).
inline std::string gp_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("''") : std::string(1, c);
  return q + "'";
}

inline std::string plot_name(const std::string& path) {
  std::string n = "fuel_vs";
  for (char c : path) n += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  std::string o;
  for (char c : n)
    if (!(c == '_' && !o.empty() && o.back() == '_')) o += c;
  return o;
}

/// The varied paths whose values are all numbers (the ones that can be drawn).
inline std::vector<std::string> numeric_columns(const Sweep& sw) {
  std::vector<std::string> out;
  for (const auto& col : sw.columns) {
    bool all = true;
    for (const auto& pt : sw.points)
      for (const auto& [p, val] : pt)
        if (p == col && !val.is_number()) all = false;
    if (all) out.push_back(col);
  }
  return out;
}

/// The plot files a merge writes (none without plots).
inline std::vector<std::string> merge_plots(const Sweep& sw, bool plots) {
  std::vector<std::string> names;
  if (plots)
    for (const auto& col : numeric_columns(sw))
      for (const char* ext : {".png", ".svg"}) names.push_back(plot_name(col) + ext);
  return names;
}

inline std::string sweep_plot_script(const Sweep& sw, const std::vector<json>& results,
                                     const std::string& term, const std::string& ext) {
  std::vector<std::string> studies;
  for (const auto& r : results)
    for (const auto& s : r["studies"]) {
      const std::string st = s.value("study", "");
      if (std::find(studies.begin(), studies.end(), st) == studies.end()) studies.push_back(st);
    }
  std::vector<std::string> cycles;
  for (const auto& c : sw.cycles)
    if (std::find(cycles.begin(), cycles.end(), c) == cycles.end()) cycles.push_back(c);
  // a cycle by its file name in the key where no other has the same one (paths made a trial's
  // key of 27 series as wide as the plot)
  const auto short_cycle = [&](const std::string& c) {
    const std::string b = std::filesystem::path(c).filename().string();
    for (const auto& o : cycles)
      if (o != c && std::filesystem::path(o).filename().string() == b) return c;
    return b;
  };
  std::ostringstream g;
  g << "set datafile separator ','\nset datafile missing ''\nset grid\nset terminal " << term
    << "\n";
  for (const auto& col : numeric_columns(sw)) {
    // one series per cycle, study and combination of the other varied values (as sweep.csv
    // writes them), so that a curve never mixes values of another path
    std::vector<std::vector<std::pair<std::string, std::string>>> others;
    for (const auto& pt : sw.points) {
      std::vector<std::pair<std::string, std::string>> o;
      for (const auto& other : sw.columns) {
        if (other == col) continue;
        json v;
        for (const auto& [p, val] : pt)
          if (p == other) v = val;
        o.emplace_back(other, csv_cell(v));
      }
      if (std::find(others.begin(), others.end(), o) == others.end()) others.push_back(o);
    }
    g << "set output " << gp_quote(plot_name(col) + "." + ext + ".part") << "\n"
      << "set title "
      << gp_quote("Fuel against " + col + (sw.name.empty() ? "" : " (" + sw.name + ")"))
      << " noenhanced\nset xlabel " << gp_quote(col) << " noenhanced\n"
      << "set ylabel 'fuel [L/100 km]'\n";
    // many series (a trial's 27): the key at the right in a small font, so that the data keep
    // the width, and each series its own colour and point shape (8 colours x 8 shapes)
    const std::size_t n = cycles.size() * studies.size() * others.size();
    g << (n > 8 ? "set key outside right top vertical font ',7' spacing 0.8\n"
                : "set key outside top center horizontal\n")
      << "plot ";
    static constexpr int shapes[] = {7, 5, 9, 11, 13, 15, 1, 2};
    std::size_t i = 0;
    std::string sep;
    for (const auto& cy : cycles)
      for (const auto& st : studies)
        for (const auto& o : others) {
          std::string when = "strcol('status') eq 'optimal' && strcol('cycle') eq " + gp_quote(cy) +
                             " && strcol('study') eq " + gp_quote(st),
                      title = short_cycle(cy) + ", study " + st;
          for (const auto& [other, text] : o) {
            when += " && strcol(" + gp_quote(other) + ") eq " + gp_quote(text);
            title += ", " + other + " = " + text;
          }
          g << sep << "'sweep.csv' using (column(" << gp_quote(col) << ")):(" << when
            << " ? column('fuel_l_per_100km') : NaN) with points pt " << shapes[(i / 8) % 8]
            << " lc " << i % 8 + 1 << " ps 1.2 title " << gp_quote(title) << " noenhanced";
          sep = ", ";
          ++i;
        }
    g << "\n";
  }
  g << "unset output\n";
  return g.str();
}

// ---- running ---------------------------------------------------------------------------------

inline std::string duration_text(double s) {
  if (!std::isfinite(s) || s < 0) return "--:--";
  const long t = std::lround(s);
  char b[32];
  if (t >= 3600)
    std::snprintf(b, sizeof b, "%ld:%02ld:%02ld", t / 3600, t / 60 % 60, t % 60);
  else
    std::snprintf(b, sizeof b, "%ld:%02ld", t / 60, t % 60);
  return b;
}

/// The result folder's lock: shared by the sweeps computing into it (the shards), exclusive for
/// phev_study runs and the merge (OutputDir).
class SharedLock {
 public:
  /// `merge`: the folder is the merge's alone from the start (no shard computing into it, and
  /// none starts): a trial's merge started beside running shards solved 56 of their cases
  /// again before it was refused, and one that shared the folder with a shard started later
  /// was refused at its end.
  SharedLock(const std::filesystem::path& dir, bool merge) {
    fd_ = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd_ < 0) {  // (it was "expected a folder, got: Not a directory" for a file)
      const int e = errno;
      throw OutputError("phev_study sweep: output folder " + dir.string() +
                        ": expected a folder that can be created, got " +
                        OutputDir::what_is_there(dir, e, {}) + ". Hint: choose another --out");
    }
    if (merge && ::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int e = errno;
      ::close(fd_);
      fd_ = -1;
      throw OutputError(
          "phev_study sweep: " + dir.string() +
          ": expected a folder no other sweep or phev_study run is using, for --merge, got " +
          (e == EWOULDBLOCK ? std::string("one in use (another run holds its lock: shards "
                                          "computing into it?)")
                            : std::strerror(e)) +
          ". Hint: wait for the shards to finish, then run --merge (it solves only the cases "
          "that are missing); or run this shard without --merge");
    }
    if (!merge && ::flock(fd_, LOCK_SH | LOCK_NB) != 0) {
      const int e = errno;
      ::close(fd_);
      fd_ = -1;
      throw OutputError(
          "phev_study sweep: " + dir.string() +
          ": expected a folder no phev_study run or sweep merge is writing to, got " +
          (e == EWOULDBLOCK ? std::string("one in use (its lock is held)") : std::strerror(e)) +
          ". Hint: wait for that run to finish, or choose another --out");
    }
  }
  ~SharedLock() { release(); }
  SharedLock(const SharedLock&) = delete;
  SharedLock& operator=(const SharedLock&) = delete;
  void release() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
};

/// Test hook: PHEV_SWEEP_TEST_SIGNAL=<n>:<INT|TERM|HUP|KILL> makes the sweep send itself that
/// signal once n cases of this run are done (tests/phev_study_sweep.sh: resume after a kill);
/// `<n>:STOP` stops the process from the worker that finished the n-th case, before it takes
/// the next (the test edits an input while it is stopped).
inline void test_signal_hook(std::size_t done, bool& sent, bool worker = false) {
  const char* hook = std::getenv("PHEV_SWEEP_TEST_SIGNAL");
  if (!hook || sent) return;
  const std::string h = hook;
  const auto colon = h.find(':');
  const std::string s = colon == std::string::npos ? "INT" : h.substr(colon + 1);
  if ((s == "STOP") != worker) return;
  const auto n = std::strtoull(h.substr(0, colon).c_str(), nullptr, 10);
  if (worker ? done != n : done < n) return;
  sent = true;
  ::kill(::getpid(), s == "KILL"   ? SIGKILL
                     : s == "STOP" ? SIGSTOP
                     : s == "TERM" ? SIGTERM
                     : s == "HUP"  ? SIGHUP
                                   : SIGINT);
}

/// The cases a warning concerns: "every case", "case 3 (<point>, cycle <c>)" or "cases 0, 2, 5
/// (3 of 8)".
inline std::string cases_text(const Sweep& sw, const std::vector<std::size_t>& cs) {
  if (cs.size() > 1 && cs.size() == sw.cases.size()) return "every case";
  if (cs.size() == 1) {
    const Case& c = sw.cases[cs[0]];
    return "case " + std::to_string(c.index) + " (" + point_text(sw, c.point) + ", cycle " +
           sw.cycles[c.cycle] + ")";
  }
  std::string s = "cases ";
  for (std::size_t i = 0; i < cs.size() && i < 8; ++i) {
    if (i) s.append(", ");
    s.append(std::to_string(cs[i]));
  }
  if (cs.size() > 8) s.append(", ...");
  return s + " (" + std::to_string(cs.size()) + " of " + std::to_string(sw.cases.size()) + ")";
}

/// Prints the warnings of the cases (per_case[i]: case i's), each text once with the cases it
/// concerns, in the order they first appear; at most `shown` texts, then how many more.
inline void print_warnings(const Sweep& sw, const std::vector<std::vector<std::string>>& per_case,
                           const char* where) {
  constexpr std::size_t shown = 12;
  std::vector<std::pair<std::string, std::vector<std::size_t>>> groups;
  std::map<std::string, std::size_t> at;
  for (std::size_t i = 0; i < per_case.size(); ++i)
    for (const auto& w : per_case[i]) {
      const auto [it, fresh] = at.emplace(w, groups.size());
      if (fresh) groups.push_back({w, {}});
      auto& cs = groups[it->second].second;
      if (cs.empty() || cs.back() != i) cs.push_back(i);
    }
  for (std::size_t g = 0; g < groups.size() && g < shown; ++g)
    std::fprintf(stderr, "phev_study sweep: warning: %s: %s\n",
                 cases_text(sw, groups[g].second).c_str(), groups[g].first.c_str());
  if (groups.size() > shown)
    std::fprintf(stderr,
                 "phev_study sweep: warning: %zu more warnings %s; every case's are in its "
                 "result (cases/<key>.json, \"warnings\") and in sweep.csv's warnings column\n",
                 groups.size() - shown, where);
}

inline int sweep_main(int argc, char** argv) {
  const SweepArgs a = parse_sweep_args(argc, argv);
  if (a.help) {
    std::fputs(usage, stdout);
    return 0;
  }
  const auto t0 = std::chrono::steady_clock::now();
  g_phase = "checking the sweep";
  Sweep sw = read_sweep(a.file);
  std::mutex mat_mutex;  // matio is not known to be thread-safe: one .mat read at a time
  const dpems::hev::ArrayReader plain = dpems::hev::mat_array_reader();
  const dpems::hev::ArrayReader mat = [&](const std::string& p, const std::string& v) {
    const std::lock_guard<std::mutex> l(mat_mutex);
    return plain(p, v);
  };
  const std::size_t cores = a.jobs ? a.jobs : usable_cores();
  FileCache cache;

  // every case checked and keyed before any solve (in parallel: parsing maps takes time)
  {
    std::atomic<std::size_t> next{0};
    std::vector<std::string> errors(sw.cases.size());
    std::vector<std::vector<std::string>> warnings(sw.cases.size());
    std::atomic<bool> failed{false};
    bool coupled = false, plain = false;  // which packs case 0's studies use (one writer)
    auto work = [&] {
      for (std::size_t i; !failed && (i = next.fetch_add(1)) < sw.cases.size();) try {
          Prepared p = prepare(sw, sw.cases[i], mat, cache, &sw.cases[i].key);
          warnings[i] = std::move(p.warnings);
          if (i == 0) {
            coupled = p.args.want_c_coupled();
            plain = p.args.want_a() || p.args.want_c_reference();
          }
        } catch (const std::exception& e) {
          errors[i] = e.what();
          failed = true;
        }
    };
    std::vector<std::thread> ts;
    {
      const detail::BlockSignals block;  // signals go to the main thread
      for (std::size_t t = 1; t < std::min(cores, sw.cases.size()); ++t) ts.emplace_back(work);
    }
    work();
    for (auto& t : ts) t.join();
    for (const auto& e : errors)
      if (!e.empty()) throw dpems::InvalidInput(e);
    // the warnings phev_study prints about questionable inputs, once per text
    print_warnings(sw, warnings, "about the inputs");
    // a pack a study does not use (a trial's C-coupled rows did not change with
    // /battery/capacity_Ah, and nothing said why)
    for (const auto& col : sw.columns) {
      if (coupled && col.rfind("/battery/", 0) == 0)
        std::fprintf(stderr,
                     "phev_study sweep: note: study C-coupled uses the pack of "
                     "/battery_temperature_dependent: its rows do not change with %s\n",
                     col.c_str());
      if (plain && col.rfind("/battery_temperature_dependent/", 0) == 0)
        std::fprintf(stderr,
                     "phev_study sweep: note: studies A, B and C use the pack of /battery: "
                     "their rows do not change with %s\n",
                     col.c_str());
    }
  }
  check_signal();

  // the shard: distinct keys in case order, dealt round-robin
  std::vector<std::size_t> mine;  // indices into sw.cases, one per distinct key
  {
    std::set<std::string> seen;
    std::size_t j = 0;
    for (const auto& c : sw.cases)
      if (seen.insert(c.key).second) {
        if (j % a.shards == a.shard - 1) mine.push_back(c.index);
        ++j;
      }
  }
  const std::filesystem::path out = a.out, cases_dir = out / "cases";
  // a merge or study run killed in its swap left a staging folder: undone first (OutputDir's
  // recovery), so that the checks below see the earlier set (a trial's every later --merge was
  // refused with "changed since")
  if (a.merge && OutputDir::has_staging(out)) OutputDir{out, false, false};
  // the merged result set would replace a phev_study run's results in the same folder
  const auto listed = manifest_stamps(out);
  if (a.merge && listed.count("summary.json"))
    throw OutputError("phev_study sweep: " + out.string() +
                      ": expected a folder for the sweep's results, got one that holds the "
                      "results of a phev_study run (summary.json, study_*.csv), which --merge "
                      "would replace. Hint: choose another --out for the sweep, or move those "
                      "results away");
  // a folder the merge cannot write its result set into: refused now, not after solving
  if (a.merge && std::filesystem::exists(out) && ::access(out.c_str(), W_OK | X_OK) != 0) {
    const int e = errno;
    throw OutputError(
        "phev_study sweep: " + out.string() +
        ": expected a folder --merge can write sweep.csv into, got: " + std::strerror(e) +
        ". Hint: make it writable (or ask its owner), or choose another --out");
  }
  // files of the user's under the merge's names, or results the user changed or made
  // read-only since: refused now, not after solving every case
  if (a.merge) {
    std::vector<std::string> names = merge_plots(sw, a.plots);
    names.insert(names.end(), {"sweep.csv", "plots.gp"});
    for (const auto& n : names) {
      struct stat st {};
      const std::string p = (out / n).string();
      if (::lstat(p.c_str(), &st) != 0) continue;
      const auto it = listed.find(n);
      const std::string why =
          refusal(AT_FDCWD, p, st, it == listed.end() ? nullptr : &it->second, false);
      if (!why.empty()) throw OutputError(refusal_message(p, why, false, "--merge"));
    }
  }
  std::error_code ec;
  // the folder, then its lock, then cases/: a refused sweep leaves no cases/ behind
  std::filesystem::create_directories(out, ec);
  SharedLock lock(out, a.merge);
  std::filesystem::create_directories(cases_dir, ec);
  if (ec || !std::filesystem::is_directory(cases_dir))
    throw OutputError("phev_study sweep: " + cases_dir.string() +
                      ": expected a folder that can be created, got: " +
                      (ec ? ec.message() : std::string("a file")) + ". Hint: choose another --out");
  const int cases_fd = ::open(cases_dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (cases_fd < 0)
    throw OutputError("phev_study sweep: cannot open " + cases_dir.string() + ": " +
                      std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{cases_fd};

  std::vector<std::size_t> todo;
  for (std::size_t i : mine)
    if (!read_result(cases_dir, sw.cases[i].key)) todo.push_back(i);
  // a folder the sweep cannot write into: refused now, not after the first solve
  if (!todo.empty() && ::access(cases_dir.c_str(), W_OK | X_OK) != 0) {
    const int e = errno;
    throw OutputError(
        "phev_study sweep: " + cases_dir.string() +
        ": expected a folder the sweep can write its results into, got: " + std::strerror(e) +
        ". Hint: make it writable (chmod u+w, or ask its owner), or choose another "
        "--out");
  }
  const std::size_t workers = std::max<std::size_t>(1, std::min(cores, todo.size()));
  // one solve per core with a single-threaded stage pass (docs/sweeps.md: faster than two
  // solves sharing threads); the cores of a sweep with fewer cases than cores go to the stage
  // passes of the two-state studies, which gain from them
  const bool one_state = sw.study == "A" || sw.study == "B";
  unsigned stage_threads =
      one_state ? 1u : static_cast<unsigned>(std::max<std::size_t>(1, cores / workers));
  // measurement knob (docs/sweeps.md, "throughput"): the stage threads of every solve
  if (const char* t = std::getenv("PHEV_SWEEP_STAGE_THREADS"))
    stage_threads = static_cast<unsigned>(detail::to_count("PHEV_SWEEP_STAGE_THREADS", t, 1, 1024));
  std::size_t distinct = 0;
  {
    std::set<std::string> k;
    for (const auto& c : sw.cases) k.insert(c.key);
    distinct = k.size();
  }
  const std::string shard_text = a.shard_source.empty() ? std::string()
                                                        : ", shard " + std::to_string(a.shard) +
                                                              "/" + std::to_string(a.shards) +
                                                              " (from " + a.shard_source + ")";
  std::fprintf(stderr,
               "sweep %s: %zu cases (%zu distinct)%s: %zu here, %zu done before, %zu to compute "
               "with %zu solve%s at a time, %u stage thread%s each\n",
               sw.name.empty() ? a.file.c_str() : sw.name.c_str(), sw.cases.size(), distinct,
               shard_text.c_str(), mine.size(), mine.size() - todo.size(), todo.size(), workers,
               workers == 1 ? "" : "s", stage_threads, stage_threads == 1 ? "" : "s");

  std::atomic<std::size_t> next{0}, done{0};
  std::vector<std::vector<std::string>> solved_warnings(sw.cases.size());  // (one writer each)
  std::mutex err_mutex;
  std::string error;
  bool cancelled_solve = false;
  auto work = [&] {
    for (std::size_t n; !g_cancel && (n = next.fetch_add(1)) < todo.size();) {
      const Case& c = sw.cases[todo[n]];
      try {
        Prepared p = prepare(sw, c, mat, cache, nullptr);
        // the key hashes the files as they were at the start; a file edited since would be
        // solved and stored under the old content's key (a trial's resumed sweep then merged
        // 40 of 72 rows solved with a map it had restored since)
        for (const auto& f : p.files)
          if (!cache.unchanged(f))
            throw dpems::InvalidInput(
                "phev_study sweep: " + f +
                ": expected the sweep's input files to stay as they were when it started, got "
                "one changed since (case " +
                std::to_string(c.index) +
                " would be solved with the new content under the old content's key). Hint: "
                "leave the inputs alone while a sweep runs; run the same command again to "
                "solve the rest with the files as they are then (finished cases are kept)");
        auto st = p.args.st;
        st.options.threads = stage_threads;
        st.options.cancel = &g_cancel;
        std::string study;
        std::vector<dpems::hev::StudyResult> rs;
        try {
          rs = run_studies(
              p.args, &*p.vf, p.vf->parallel, p.cycle, st, [&](const std::string& s) { study = s; },
              [] {
                if (g_cancel) throw dpems::Cancelled("cancelled");
              });
        } catch (...) {
          // (a trial's boundary-line error stopped the sweep without naming the case)
          dpems::hev::detail::rethrow_in_cli_words("phev_study sweep: " + sw.path + ": case " +
                                                   std::to_string(c.index) + " (" +
                                                   point_text(sw, c.point) + ", cycle " +
                                                   sw.cycles[c.cycle] + "), study " + study + ": ");
        }
        write_atomically(cases_fd, cases_dir.string(), c.key + ".json",
                         result_text(sw, c, rs, p.warnings, p.args.st));
        for (const auto& r : rs)
          for (const auto& w : dpems::hev::detail::solve_warnings(r, p.args.st))
            solved_warnings[c.index].push_back(w);
        bool stopped = false;
        test_signal_hook(++done, stopped, true);
      } catch (const dpems::Cancelled&) {
        const std::lock_guard<std::mutex> l(err_mutex);
        cancelled_solve = true;
      } catch (const std::exception& e) {
        const std::lock_guard<std::mutex> l(err_mutex);
        if (error.empty()) error = e.what();
        g_cancel = true;  // the other workers stop too
      }
    }
  };
  const auto t_run = std::chrono::steady_clock::now();
  {
    std::vector<std::thread> ts;
    {
      const detail::BlockSignals block;  // signals go to the main thread
      for (std::size_t t = 0; t < (todo.empty() ? 0 : workers); ++t) ts.emplace_back(work);
    }
    // progress: a bar updated in place on a terminal (4 times a second), a line every 10 s
    // otherwise; the test hook sends its signal from here
    const bool tty = ::isatty(2) != 0;
    double last = 0;
    bool hook_sent = false;
    auto show = [&](bool final) {
      const double el = dpems::detail::seconds_since(t_run);
      const std::size_t d = done.load();
      const double rate = el > 0 ? static_cast<double>(d) / el : 0;
      const double left = rate > 0 ? static_cast<double>(todo.size() - d) / rate : NAN;
      const int width = 30;
      const int fill = todo.empty() ? width : static_cast<int>(width * d / todo.size());
      // (the last line of a stopped run: no time left to show, a trial saw "0:00 left")
      const std::string rest = !final            ? duration_text(left) + " left"
                               : d < todo.size() ? std::string("stopped")
                                                 : duration_text(0.0) + " left";
      std::fprintf(stderr, "%s[%s%s] %zu/%zu cases  %.2f cases/s  %s%s", tty ? "\r" : "",
                   std::string(static_cast<std::size_t>(fill), '#').c_str(),
                   std::string(static_cast<std::size_t>(width - fill), '.').c_str(), d, todo.size(),
                   rate, rest.c_str(), tty && !final ? "" : "\n");
    };
    while (!todo.empty() && done.load() < todo.size() && !g_cancel) {
      const timespec ts_sleep{0, 50'000'000};
      ::nanosleep(&ts_sleep, nullptr);
      test_signal_hook(done.load(), hook_sent);
      const double el = dpems::detail::seconds_since(t_run);
      if (!a.quiet && ((tty && el - last >= 0.25) || (!tty && el - last >= 10))) {
        last = el;
        show(false);
      }
    }
    for (auto& t : ts) t.join();
    if (!a.quiet && !todo.empty()) show(true);
  }
  (void)cancelled_solve;
  if (!error.empty()) {
    // a case failed at run time (the checks passed): the finished ones are kept
    throw dpems::RuntimeFailure(error + " (" + std::to_string(done.load()) +
                                " cases of this run were finished and are kept in " +
                                cases_dir.string() + ")");
  }
  if (g_signal) {
    std::fprintf(stderr,
                 "\nphev_study sweep: interrupted by %s after %zu of %zu cases; their results are "
                 "kept in %s. Hint: run the same command again to resume\n",
                 signal_name(g_signal), done.load(), todo.size(), cases_dir.string().c_str());
    return 128 + g_signal;
  }
  print_warnings(sw, solved_warnings, "after this run's solves");
  std::fprintf(stderr, "sweep: computed %zu cases in %.2f s (%.2f s in all)%s; results in %s\n",
               done.load(), dpems::detail::seconds_since(t_run), dpems::detail::seconds_since(t0),
               shard_text.c_str(), cases_dir.string().c_str());
  if (!a.merge) return 0;

  // the merge: every case's result, one table, plots; swapped in as a result set
  g_phase = "merging";
  std::vector<json> results(sw.cases.size());
  std::vector<std::size_t> missing;
  for (const auto& c : sw.cases) {
    auto r = read_result(cases_dir, c.key);
    if (r)
      results[c.index] = std::move(*r);
    else
      missing.push_back(c.index);
  }
  if (!missing.empty()) {
    std::string list;
    for (std::size_t i = 0; i < missing.size() && i < 10; ++i)
      list += (i ? ", " : "") + std::to_string(missing[i]);
    std::fprintf(stderr,
                 "phev_study sweep: --merge: expected the results of all %zu cases, got %zu; "
                 "missing cases %s%s. Hint: run the shards that are missing (or the sweep "
                 "without --shard), then --merge again\n",
                 sw.cases.size(), sw.cases.size() - missing.size(), list.c_str(),
                 missing.size() > 10 ? ", ..." : "");
    return 5;
  }
  lock.release();                   // the result set takes the folder's exclusive lock
  OutputDir od(out, false, false);  // (sweep has no --force)
  {
    std::vector<std::string> inputs{sw.path, sw.vehicle_path};
    inputs.insert(inputs.end(), sw.cycle_paths.begin(), sw.cycle_paths.end());
    od.protect(inputs, {});  // the sweep's own files are never moved aside with the old set
  }
  // the plots draw optimal rows only (a suboptimal fuel is an upper bound; a trial's plots
  // drew them alike); none of them: no plots (gnuplot failed on them, exit 4)
  bool drawable = false;
  for (const auto& r : results)
    for (const auto& s : r["studies"])
      drawable = drawable || (s.value("status", "") == "optimal" &&
                              s.contains("fuel_l_per_100km") && s["fuel_l_per_100km"].is_number());
  const std::string blocker = a.plots && drawable ? plot_blocker(sw) : "";
  const std::vector<std::string> plots = merge_plots(sw, a.plots && drawable && blocker.empty());
  if (a.plots && !drawable && !merge_plots(sw, true).empty())
    std::fprintf(stderr, "sweep: no plots: no row is optimal, so there is no fuel to draw\n");
  if (!blocker.empty() && !merge_plots(sw, true).empty())
    std::fprintf(stderr,
                 "sweep: no plots: %s holds a comma, a quote or a line break, which gnuplot's "
                 "CSV reading splits (sweep.csv quotes it and is complete). Hint: rename it "
                 "without those characters to get the plots\n",
                 blocker.c_str());
  od.claim("sweep.csv");
  if (a.plots) od.claim("plots.gp");
  for (const auto& p : plots) od.claim(p);
  od.write("sweep.csv", table_text(sw, results));
  std::string problem;
  PlotOutcome po = PlotOutcome::drawn;
  if (a.plots && !plots.empty()) {
    po = run_gnuplot(
        od,
        sweep_plot_script(sw, results, "pngcairo size 1000,600 font ',10'", "png") +
            sweep_plot_script(sw, results, "svg size 1000,600 dynamic font ',10'", "svg"),
        plots, problem);
    if (po == PlotOutcome::failed) keep_plot_log(od, problem);
  }
  check_signal();
  phase("commit");
  if (!od.commit([] { return g_signal != 0; }, [](const std::string& p) { phase(p); }))
    throw Interrupted{"commit"};
  if (const std::string w = od.staging_left(); !w.empty()) std::fprintf(stderr, "%s\n", w.c_str());
  if (g_signal) {  // arrived while the set was being swapped in: the new set is whole
    std::fprintf(stderr,
                 "\nsweep: interrupted by %s after the merged results were in place in %s\n",
                 signal_name(g_signal), out.string().c_str());
    return 128 + g_signal;
  }
  std::size_t rows = 0, not_optimal = 0, warned = 0;
  for (const auto& r : results)
    for (const auto& s : r["studies"]) {
      ++rows;
      if (s.value("status", "") != "optimal") ++not_optimal;
      if (!row_warnings(r, s).empty()) ++warned;
    }
  std::fprintf(stderr, "sweep: merged %zu cases (%zu rows) into %s%s\n", sw.cases.size(), rows,
               (out / "sweep.csv").string().c_str(),
               po == PlotOutcome::drawn && !plots.empty() ? " with plots fuel_vs_*.png/.svg" : "");
  if (not_optimal)
    std::fprintf(stderr, "sweep: %zu rows without optimum (see their status in sweep.csv%s)\n",
                 not_optimal, plots.empty() ? "" : "; the plots draw optimal rows only");
  if (warned)
    std::fprintf(stderr, "sweep: %zu rows with warnings (see their warnings column in sweep.csv)\n",
                 warned);
  if (po == PlotOutcome::failed) {
    std::fprintf(stderr, "phev_study sweep: plotting failed: %s. sweep.csv is complete; hint: %s\n",
                 problem.c_str(), plot_hint(problem).c_str());
    return 4;
  }
  return 0;
}

}  // namespace phev::sweep

namespace phev {
using sweep::sweep_main;
}  // namespace phev
