#pragma once
/// \file hev/vehicle_file.hpp
/// JSON vehicle description files (schema: docs/vehicle-files.md), read with nlohmann-json.
/// This header is optional: only code that includes it needs `<nlohmann/json.hpp>` (Debian
/// `nlohmann-json3-dev`); the engine and the other headers stay dependency-free.
///
/// Every parameter of a parallel or series hybrid is in the file; component maps are CSV files
/// (paths relative to the vehicle file), inline arrays, or MATLAB variables (through an
/// `ArrayReader`, e.g. `dpems::hev::mat_array_reader()` of <dpems/hev/mat.hpp>). Every bad key,
/// type, unit range or missing map is an `InvalidInput` naming the file and the JSON path, e.g.
/// "dpems: car.json: /battery/capacity_Ah: expected a number in (0, 10000] Ah, got -6."; keys
/// the schema does not know are errors, so that a typo is never ignored.

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <unistd.h>

#include "dpems/error.hpp"
#include "dpems/hev/components.hpp"
#include "dpems/hev/csv.hpp"
#include "dpems/hev/parallel_hev.hpp"
#include "dpems/hev/series_hev.hpp"

namespace dpems::hev {

/// A numeric matrix read from a foreign file (row-major; a vector is 1 x n or n x 1).
struct NumericArray {
  std::size_t rows = 0;        ///< number of rows
  std::size_t cols = 0;        ///< number of columns
  std::vector<double> values;  ///< rows x cols values, row-major
};

/// Reads variable `variable` of file `path` as a numeric array (throws InvalidInput when it
/// cannot). The vehicle loader calls it for maps given as `{"file": "x.mat", ...}`.
using ArrayReader =
    std::function<NumericArray(const std::string& path, const std::string& variable)>;

/// Grids, initial state, targets and reporting constants of a vehicle file.
struct VehicleSettings {
  double soc_lo = 0.4;                   ///< SOC grid lower bound
  double soc_hi = 0.7;                   ///< SOC grid upper bound
  std::size_t soc_points = 61;           ///< SOC grid points
  double temp_lo_C = 10.0;               ///< temperature grid lower bound (deg C)
  double temp_hi_C = 30.0;               ///< temperature grid upper bound (deg C)
  std::size_t temp_points = 41;          ///< temperature grid points
  std::size_t control_points = 21;       ///< points of the control axis (u, or P_g for a series)
  double soc0 = 0.55;                    ///< initial SOC
  double temp0_C = 20.0;                 ///< initial battery temperature (deg C)
  double soc_final_lo = 0.55;            ///< final SOC target, lower end
  double soc_final_hi = 0.56;            ///< final SOC target, upper end
  double temp_final_lo_C = 15.0;         ///< final temperature target, lower end (deg C)
  double temp_final_hi_C = 25.0;         ///< final temperature target, upper end (deg C)
  double fuel_density_kg_per_l = 0.745;  ///< for L/100 km
};

/// A loaded vehicle file.
struct VehicleFile {
  std::string path;          ///< the file it came from
  std::string name;          ///< "name" of the file (may be empty)
  std::string architecture;  ///< "parallel" or "series"
  ParallelHev parallel;      ///< the vehicle when architecture == "parallel"
  SeriesHev series;          ///< the vehicle when architecture == "series"
  /// The temperature-dependent pack of a parallel vehicle (`battery_temperature_dependent`),
  /// when the file has one.
  std::optional<BatteryElectricByTemp> temperature_dependent_pack;
  VehicleSettings settings;  ///< grids, initial state and targets
  /// A parallel vehicle's gears on cycles without them: `transmission/shift_rule`, or, without
  /// it, `ShiftRule::from_ratios` of the transmission (one upshift speed per gear change).
  ShiftRule shift_rule;
  /// Every file the description names (maps, tables), as resolved against its folder, in the
  /// order read; `path` itself is not among them. A program that writes results can check that
  /// none of them is overwritten.
  std::vector<std::string> files;
  bool is_series() const noexcept { return architecture == "series"; }  ///< a series hybrid
};

namespace detail {
using json = nlohmann::json;

/// nlohmann's message without its "[json.exception.parse_error.101] " tag.
inline std::string json_error_text(const std::exception& e) {
  const std::string m = e.what();
  const auto p = m.find("] ");
  const std::string t =
      m.rfind("[json.exception.", 0) == 0 && p != std::string::npos ? m.substr(p + 2) : m;
  std::string o;  // the bytes it quotes from the file, control and non-ASCII ones as \xNN
  for (const char ch : t) {
    const auto b = static_cast<unsigned char>(ch);
    if (b >= 0x20 && b < 0x7f) {
      o += ch;
      continue;
    }
    char x[8];
    std::snprintf(x, sizeof x, "\\x%02X", static_cast<unsigned>(b));
    o += x;
  }
  return o;
}
/// The hint of a JSON document that does not parse (`e`, the parser's exception): a number
/// beyond a double's range has no line and column in the parser's message (a trial's 1e999 was
/// told to look near the ones shown).
inline std::string json_error_hint(const std::exception& e) {
  if (std::string(e.what()).find("number overflow") != std::string::npos)
    return "every number must fit a double (about 1.8e308 at most): find that number in the "
           "file and write it in range (a unit slip?)";
  return "check the syntax near the line and column shown (a missing comma or quote)";
}

/// Parses JSON `text` (a file `path` names in messages) as `Json` (nlohmann::json or
/// ordered_json), refusing a key that appears twice in one object: the parser would keep the
/// last silently. Syntax errors throw Json::parse_error, a repeated key InvalidInput with its
/// JSON pointer.
template <class Json>
Json parse_json_unique_keys(std::string_view text, const std::string& path) {
  struct Frame {
    bool object = false;
    std::vector<std::string> keys;  ///< the object's keys so far (objects are small)
    std::string token;              ///< this container's key or index in its parent
    std::size_t count = 0;          ///< an array's elements so far
  };
  std::vector<Frame> frames;
  auto pointer = [&frames] {
    std::string p;
    for (std::size_t i = 1; i < frames.size(); ++i) p += "/" + frames[i].token;
    return p;
  };
  auto parent_token = [&frames]() -> std::string {
    if (frames.empty()) return "";
    const Frame& f = frames.back();
    return f.object ? (f.keys.empty() ? "" : f.keys.back()) : std::to_string(f.count);
  };
  typename Json::parser_callback_t cb = [&](int, typename Json::parse_event_t ev,
                                            Json& parsed) -> bool {
    using E = typename Json::parse_event_t;
    if (ev == E::object_start || ev == E::array_start) {
      frames.push_back({ev == E::object_start, {}, parent_token(), 0});
    } else if (ev == E::key) {
      const std::string k = parsed.template get<std::string>();
      Frame& f = frames.back();
      if (std::find(f.keys.begin(), f.keys.end(), k) != f.keys.end())
        dpems::detail::fail_input(path + ": " + (pointer().empty() ? "/" : pointer()),
                                  "each key once in an object", "\"" + k + "\" twice",
                                  "remove one of them (JSON parsers keep the last one silently)");
      f.keys.push_back(k);
    } else if (ev == E::object_end || ev == E::array_end) {
      frames.pop_back();
      if (!frames.empty() && !frames.back().object) ++frames.back().count;
    } else if (ev == E::value && !frames.empty() && !frames.back().object) {
      ++frames.back().count;
    }
    return true;
  };
  return Json::parse(text.begin(), text.end(), cb, true, /*ignore_comments=*/false);
}

inline std::string type_name(const json& j) {
  switch (j.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::boolean:
      return "a boolean";
    case json::value_t::string:
      return "a string";
    case json::value_t::array:
      return "an array";
    case json::value_t::object:
      return "an object";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
    case json::value_t::number_float:
      return "a number";
    default:
      return "an unsupported value";
  }
}
inline std::string shown_json(const json& j) {
  if (j.is_number()) return dpems::detail::num(j.get<double>());
  if (j.is_string()) return "\"" + detail::shown(j.get<std::string>()) + "\"";
  return type_name(j);
}

/// Everything a node needs to report errors and to resolve files.
struct Context {
  std::string file;  ///< the vehicle file (in messages)
  std::string dir;   ///< its folder, for relative paths ("" = working directory)
  const ArrayReader* reader = nullptr;
  std::vector<std::string>* files = nullptr;  ///< collects the resolved paths (VehicleFile::files)
};

/// A position in the JSON document: the value and its JSON pointer.
class Node {
 public:
  Node(const json& j, std::string ptr, const Context& c) : j_(&j), ptr_(std::move(ptr)), c_(&c) {}
  const json& value() const { return *j_; }
  const std::string& pointer() const { return ptr_; }
  const Context& context() const { return *c_; }

  [[noreturn]] void fail(const std::string& expected, const std::string& got,
                         const std::string& hint) const {
    dpems::detail::fail_input(c_->file + ": " + (ptr_.empty() ? "/" : ptr_), expected, got, hint);
  }
  /// Checks that this is an object whose keys are all in `allowed`.
  const Node& object(std::initializer_list<std::string_view> allowed) const {
    if (!j_->is_object()) fail("an object", type_name(*j_), "see docs/vehicle-files.md");
    for (auto it = j_->begin(); it != j_->end(); ++it) {
      bool ok = false;
      for (auto a : allowed) ok = ok || it.key() == a;
      if (!ok) {
        std::string keys;
        for (auto a : allowed) keys += (keys.empty() ? "" : ", ") + std::string(a);
        Node(it.value(), ptr_ + "/" + it.key(), *c_)
            .fail("a known key (" + keys + ")",
                  "the unknown key \"" + detail::shown(it.key()) + "\"",
                  "check the spelling; unknown keys are errors so that typos are not ignored");
      }
    }
    return *this;
  }
  bool has(const std::string& key) const { return j_->is_object() && j_->contains(key); }
  Node at(const std::string& key) const {
    if (!has(key))
      Node(*j_, ptr_ + "/" + key, *c_)
          .fail("a value (the key is required)", "nothing",
                "see docs/vehicle-files.md for the "
                "key's meaning and unit");
    return Node((*j_)[key], ptr_ + "/" + key, *c_);
  }
  Node operator[](std::size_t i) const {
    return Node((*j_)[i], ptr_ + "/" + std::to_string(i), *c_);
  }

  /// The hint for a value that is not a number: a number in quotes loses them, a quoted NaN or
  /// infinity has no JSON form (a trial's "nan" was told to lose its quotes: invalid JSON).
  std::string quoted_hint() const {
    if (!j_->is_string()) return "write a number";
    const std::string t = j_->get<std::string>();
    if (nan_or_inf(trim(t)))
      return "JSON has no NaN or infinity, and the key needs a finite number: write one";
    // "5 Ah": a number with its unit (the key's name has the unit)
    char* end = nullptr;
    (void)std::strtod(t.c_str(), &end);
    if (end != t.c_str() && *end != '\0')
      return "write the number alone, without quotes and without its unit (the key's name "
             "gives the unit)";
    return "write the number without quotes";
  }

  /// A finite number within [lo, hi] (or (lo, hi] when `open_lo`); `unit` is shown.
  double number(double lo, double hi, const std::string& unit, bool open_lo = false,
                const std::string& hint = "") const {
    const std::string range = (open_lo ? "(" : "[") + dpems::detail::num(lo) + ", " +
                              dpems::detail::num(hi) + "]" + (unit.empty() ? "" : " " + unit);
    if (!j_->is_number()) fail("a number in " + range, shown_json(*j_), quoted_hint());
    const double v = j_->get<double>();
    if (!std::isfinite(v) || (open_lo ? !(v > lo) : !(v >= lo)) || !(v <= hi))
      fail("a number in " + range, dpems::detail::num(v),
           hint.empty() ? "check the unit in the key's name" : hint);
    return v;
  }
  /// A whole number within [lo, hi].
  std::size_t count(std::size_t lo, std::size_t hi) const {
    const std::string range =
        "a whole number from " + std::to_string(lo) + " to " + std::to_string(hi);
    if (!j_->is_number()) fail(range, shown_json(*j_), quoted_hint());
    const double v = j_->get<double>();
    if (!(v >= static_cast<double>(lo) && v <= static_cast<double>(hi)) || v != std::floor(v))
      fail(range, dpems::detail::num(v),
           v != std::floor(v) ? "a count has no fraction" : "check the count");
    return static_cast<std::size_t>(v);
  }
  std::string string() const {
    if (!j_->is_string()) fail("a string", shown_json(*j_), "");
    return j_->get<std::string>();
  }
  /// An array of finite numbers (at least `min_size`), each in [lo, hi].
  std::vector<double> numbers(std::size_t min_size, double lo, double hi, const std::string& unit,
                              const std::string& hint = "") const {
    if (!j_->is_array()) fail("an array of numbers", shown_json(*j_), "");
    if (j_->size() < min_size)
      fail("an array of at least " + std::to_string(min_size) + " numbers",
           std::to_string(j_->size()) + " entries", "");
    std::vector<double> v;
    for (std::size_t i = 0; i < j_->size(); ++i)
      v.push_back((*this)[i].number(lo, hi, unit, false, hint));
    return v;
  }
  /// [lo, hi] with lo <= hi.
  std::pair<double, double> range(double lo, double hi, const std::string& unit,
                                  const std::string& hint = "") const {
    const auto v = numbers(2, lo, hi, unit, hint);
    if (v.size() != 2) fail("[lo, hi]", std::to_string(v.size()) + " numbers", "");
    if (v[0] > v[1])
      fail("lo <= hi", dpems::detail::num(v[0]) + " > " + dpems::detail::num(v[1]), "");
    return {v[0], v[1]};
  }
  /// A file path relative to the vehicle file's folder (absolute paths as they are).
  std::string path() const {
    const std::string p = string();
    if (p.empty()) fail("a file path", "an empty string", "");
    std::string full = (p[0] == '/' || c_->dir.empty()) ? p : c_->dir + "/" + p;
    if (c_->files && std::find(c_->files->begin(), c_->files->end(), full) == c_->files->end())
      c_->files->push_back(full);
    return full;
  }
  /// `path()` of a file that must exist, or an error that says where it was looked for.
  std::string existing_path() const {
    const std::string full = path();
    if (::access(full.c_str(), F_OK) != 0) {
      const int e = errno;
      if (e != ENOENT) unreachable_path(full, e);
      const std::string p = string();
      const std::string where = p[0] == '/'
                                    ? std::string("(an absolute path)")
                                    : "(relative to the vehicle file's folder " +
                                          (c_->dir.empty() ? std::string(".") : c_->dir) + ")";
      fail("an existing file " + where, shown_json(*j_) + " (" + full + ")",
           "a vehicle file copied to another folder, or reached through a symbolic link (the "
           "link's folder counts), keeps its relative map paths: copy the maps beside it, or "
           "give absolute paths (e.g. to the repository's data/ folder)");
    }
    return full;
  }

 private:
  /// The error for a path `full` that access() failed on with `e` other than ENOENT: the file
  /// may well be there (a trial's map folder without search permission was "not an existing
  /// file ... copy the maps beside it").
  [[noreturn]] void unreachable_path(const std::string& full, int e) const {
    if (e == EACCES) {
      // the first folder on the way that this user may not search
      std::string blocked;
      for (std::size_t i = full.find('/', 1); i != std::string::npos && blocked.empty();
           i = full.find('/', i + 1))
        if (::access(full.substr(0, i).c_str(), X_OK) != 0 && errno == EACCES)
          blocked = full.substr(0, i);
      fail("a file this user can reach", "permission denied on the way to " + full,
           blocked.empty() ? "check the permissions of its folders (each needs x, search)"
                           : "the folder " + blocked +
                                 " has no search permission (x) for this user: chmod a+x " +
                                 blocked + ", or copy the maps to a folder of yours");
    }
    fail("a file path that can be followed", full + ": " + std::strerror(e),
         e == ENOTDIR ? "a part of the path is a file, not a folder"
         : e == ELOOP ? "a loop of symbolic links on the way"
                      : "check the path");
  }

  const json* j_;
  std::string ptr_;
  const Context* c_;
};

inline bool ends_with(const std::string& s, std::string_view e) {
  return s.size() >= e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0;
}
inline std::string print17(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

/// A table with named columns (all `columns` required) from a map reference: a CSV file path
/// (string, or {"file": "x.csv"}), a MATLAB file {"file": "x.mat", "variables": {"column":
/// "variable", ...}} (a column without entry reads the variable of its own name), or inline
/// columns {"column": [numbers], ...}.
inline CsvTable columns_table(const Node& n, const std::vector<std::string>& columns) {
  const Context& c = n.context();
  const std::string where = c.file + ": " + n.pointer();
  if (n.value().is_string()) {
    CsvTable t = read_csv(n.existing_path());
    for (const auto& col : columns) (void)t.column(col);
    return t;
  }
  std::vector<std::string_view> keys{"file", "variables"};
  for (const auto& col : columns) keys.push_back(col);
  if (!n.value().is_object())
    n.fail("a map: a file path, {\"file\": ...} or inline columns", type_name(n.value()),
           "see docs/vehicle-files.md, \"Maps\"");
  // (initializer_list from a vector: check keys by hand)
  for (auto it = n.value().begin(); it != n.value().end(); ++it) {
    bool ok = false;
    for (auto k : keys) ok = ok || it.key() == k;
    if (!ok) {
      std::string list;
      for (auto k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
      Node(it.value(), n.pointer() + "/" + it.key(), c)
          .fail("a known key (" + list + ")", "the unknown key \"" + detail::shown(it.key()) + "\"",
                "check the spelling; unknown keys are errors");
    }
  }
  CsvTable t;
  t.header = columns;
  if (n.has("file")) {
    const Node f = n.at("file");
    const std::string path = f.path();
    if (ends_with(path, ".mat")) {
      if (!c.reader || !*c.reader)
        f.fail("a reader for MATLAB files", "none",
               "include <dpems/hev/mat.hpp>, link libmatio and pass dpems::hev::mat_array_reader()"
               " (phev_study does)");
      std::vector<std::vector<double>> cols;
      for (const auto& col : columns) {
        std::string var = col;
        if (n.has("variables")) {
          const Node vs = n.at("variables");
          if (!vs.value().is_object())
            vs.fail("an object {column: variable}", type_name(vs.value()), "");
          for (auto it = vs.value().begin(); it != vs.value().end(); ++it) {
            bool known = false;
            for (const auto& k : columns) known = known || it.key() == k;
            if (!known)
              Node(it.value(), vs.pointer() + "/" + it.key(), c)
                  .fail("one of the map's columns", "\"" + detail::shown(it.key()) + "\"", "");
          }
          if (vs.has(col)) var = vs.at(col).string();
        }
        const NumericArray a = (*c.reader)(path, var);
        if (a.rows != 1 && a.cols != 1)
          f.fail("a vector in variable '" + var + "'",
                 std::to_string(a.rows) + " x " + std::to_string(a.cols), "");
        cols.push_back(a.values);
      }
      for (std::size_t i = 0; i < cols[0].size(); ++i) {
        std::vector<double> row;
        for (std::size_t j = 0; j < cols.size(); ++j) {
          if (cols[j].size() != cols[0].size())
            f.fail("variables of equal length",
                   std::to_string(cols[0].size()) + " and " + std::to_string(cols[j].size()) +
                       " values",
                   "");
          row.push_back(cols[j][i]);
        }
        t.rows.push_back(std::move(row));
        t.line.push_back(i + 1);
      }
      t.source = path;
      return t;
    }
    if (n.has("variables")) n.at("variables").fail("no \"variables\" for a CSV file", "some", "");
    for (const auto& col : columns)
      if (n.has(col)) n.at(col).fail("either a file or inline columns", "both", "");
    CsvTable r = read_csv(path);
    for (const auto& col : columns) (void)r.column(col);
    return r;
  }
  if (n.has("variables")) n.at("variables").fail("a \"file\" beside \"variables\"", "none", "");
  t.source = where;
  std::vector<std::vector<double>> cols;
  for (const auto& col : columns)
    cols.push_back(n.at(col).numbers(2, -std::numeric_limits<double>::max(),
                                     std::numeric_limits<double>::max(), ""));
  for (std::size_t j = 1; j < cols.size(); ++j)
    if (cols[j].size() != cols[0].size())
      n.at(columns[j])
          .fail(std::to_string(cols[0].size()) + " numbers (as many as " + columns[0] + ")",
                std::to_string(cols[j].size()), "every column needs one value per row");
  for (std::size_t i = 0; i < cols[0].size(); ++i) {
    std::vector<double> row;
    for (const auto& col : cols) row.push_back(col[i]);
    t.rows.push_back(std::move(row));
    t.line.push_back(i + 1);
  }
  return t;
}

/// A 2-D efficiency map as the CSV form (first column speeds, header torques): a CSV file, a
/// MATLAB file {"file", "variables": {"speed_rad_s", "torque_Nm", "efficiency"}} or inline
/// {"speed_rad_s": [...], "torque_Nm": [...], "efficiency": [[row per speed], ...]}.
inline CsvTable efficiency_map_table(const Node& n) {
  const Context& c = n.context();
  if (n.value().is_string()) return read_csv(n.existing_path());
  n.object({"file", "variables", "speed_rad_s", "torque_Nm", "efficiency"});
  std::vector<double> w, T, eta;
  std::size_t rows = 0, cols = 0;
  std::string source = c.file + ": " + n.pointer();
  if (n.has("file")) {
    const Node f = n.at("file");
    const std::string path = f.path();
    if (!ends_with(path, ".mat")) {
      if (n.has("variables")) n.at("variables").fail("no \"variables\" for a CSV file", "some", "");
      return read_csv(path);
    }
    if (!c.reader || !*c.reader)
      f.fail("a reader for MATLAB files", "none",
             "include <dpems/hev/mat.hpp>, link libmatio and pass dpems::hev::mat_array_reader()");
    std::string vw = "speed_rad_s", vT = "torque_Nm", ve = "efficiency";
    if (n.has("variables")) {
      const Node vs = n.at("variables");
      vs.object({"speed_rad_s", "torque_Nm", "efficiency"});
      if (vs.has("speed_rad_s")) vw = vs.at("speed_rad_s").string();
      if (vs.has("torque_Nm")) vT = vs.at("torque_Nm").string();
      if (vs.has("efficiency")) ve = vs.at("efficiency").string();
    }
    const NumericArray aw = (*c.reader)(path, vw), aT = (*c.reader)(path, vT),
                       ae = (*c.reader)(path, ve);
    w = aw.values;
    T = aT.values;
    if (ae.rows != w.size() || ae.cols != T.size())
      f.fail("variable '" + ve + "' of " + std::to_string(w.size()) + " x " +
                 std::to_string(T.size()) + " (speeds x torques)",
             std::to_string(ae.rows) + " x " + std::to_string(ae.cols), "rows are speeds");
    eta = ae.values;
    rows = w.size();
    cols = T.size();
    source = path;
  } else {
    w = n.at("speed_rad_s").numbers(2, 0, 1e5, "rad/s");
    T = n.at("torque_Nm").numbers(2, 0, 1e6, "N m");
    const Node e = n.at("efficiency");
    if (!e.value().is_array() || e.value().size() != w.size())
      e.fail(
          "an array of " + std::to_string(w.size()) + " rows (one per speed)",
          e.value().is_array() ? std::to_string(e.value().size()) + " rows" : type_name(e.value()),
          "");
    for (std::size_t i = 0; i < w.size(); ++i) {
      const auto r = e[i].numbers(T.size(), 0, 1, "");
      if (r.size() != T.size())
        e[i].fail(std::to_string(T.size()) + " efficiencies (one per torque)",
                  std::to_string(r.size()), "");
      eta.insert(eta.end(), r.begin(), r.end());
    }
    rows = w.size();
    cols = T.size();
  }
  CsvTable t;
  t.source = source;
  t.header.push_back("w_rad_s\\T_Nm");
  for (double x : T) t.header.push_back(print17(x));
  for (std::size_t i = 0; i < rows; ++i) {
    std::vector<double> row{w[i]};
    for (std::size_t j = 0; j < cols; ++j) row.push_back(eta[i * cols + j]);
    t.rows.push_back(std::move(row));
    t.line.push_back(i + 1);
  }
  return t;
}

inline Vehicle read_vehicle(const Node& n) {
  n.object({"mass_kg", "wheel_radius_m", "rolling_coefficient", "gravity_mps2", "aerodynamics"});
  Vehicle v;
  // from 50 kg: a road vehicle's mass in kg (2.3 is a mass in tonnes)
  v.mass_kg = n.at("mass_kg").number(50, 1e5, "kg", false, "the mass is in kg, not tonnes");
  v.wheel_radius_m = n.at("wheel_radius_m").number(0, 5, "m", true);
  v.rolling_coefficient =
      n.at("rolling_coefficient").number(0, 0.1, "", false, "c_r is a ratio (about 0.008-0.015)");
  if (n.has("gravity_mps2")) v.gravity_mps2 = n.at("gravity_mps2").number(0, 30, "m/s^2", true);
  const Node a = n.at("aerodynamics");
  if (a.has("coefficient_Ns2pm2")) {
    a.object({"coefficient_Ns2pm2"});
    v.aero_coeff_Ns2pm2 = a.at("coefficient_Ns2pm2").number(0, 100, "N s^2/m^2");
  } else {
    a.object({"air_density_kg_m3", "drag_coefficient", "frontal_area_m2"});
    v.aero_coeff_Ns2pm2 = 0.5 * a.at("air_density_kg_m3").number(0, 10, "kg/m^3", true) *
                          a.at("drag_coefficient").number(0, 5, "") *
                          a.at("frontal_area_m2").number(0, 100, "m^2");
  }
  return v;
}

inline Motor read_motor(const Node& n) {
  n.object({"efficiency_map", "max_torque", "inertia_kgm2"});
  Motor m = Motor::from_tables(efficiency_map_table(n.at("efficiency_map")),
                               columns_table(n.at("max_torque"), {"w_rad_s", "T_max_Nm"}));
  m.inertia_kgm2 = n.at("inertia_kgm2").number(0, 100, "kg m^2");
  return m;
}

inline Engine read_engine(const Node& n, bool with_inertia) {
  if (with_inertia)
    n.object({"map", "inertia_kgm2", "idle_speed_rad_s", "lower_heating_value_J_per_kg"});
  else
    n.object({"map", "idle_speed_rad_s", "lower_heating_value_J_per_kg"});
  Engine e = Engine::from_table(
      columns_table(n.at("map"), {"w_rad_s", "T_drag_Nm", "eta_internal", "T_max_Nm"}));
  if (with_inertia) e.inertia_kgm2 = n.at("inertia_kgm2").number(0, 100, "kg m^2");
  e.idle_speed_rad_s = n.at("idle_speed_rad_s").number(0, 2000, "rad/s");
  if (!(e.idle_speed_rad_s < e.max_speed_rad_s()))  // an engine that cannot run at all
    n.at("idle_speed_rad_s")
        .fail("an idle speed below the engine map's highest speed, " +
                  dpems::detail::num(e.max_speed_rad_s()) + " rad/s",
              dpems::detail::num(e.idle_speed_rad_s) + " rad/s",
              "the speed is in rad/s, not rpm (800 rpm is 83.8 rad/s)");
  e.lower_heating_value_J_per_kg =
      n.at("lower_heating_value_J_per_kg")
          .number(1e6, 2e8, "J/kg", false, "gasoline is 42.5e6 J/kg (not MJ/kg)");
  return e;
}

/// A traction pack delivers kilowatts: its largest power V_oc^2 / (4 R_dis) over the rows of
/// table `t` (pack values `voc`, `rd`) is at least 1 kW (the reference pack: 52 kW). Below,
/// the voltage and resistance columns are swapped or the resistance is in milliohm.
inline void check_pack_power(const Node& n, const CsvTable& t, const std::vector<double>& voc,
                             const std::vector<double>& rd, const std::string& columns) {
  using dpems::detail::num;
  std::size_t ib = 0;
  double best = -1;
  for (std::size_t i = 0; i < voc.size(); ++i) {
    const double w = voc[i] * voc[i] / (4 * rd[i]);
    if (w > best) best = w, ib = i;
  }
  if (voc.empty() || best >= 1000) return;
  n.fail(
      "a pack that can deliver at least 1 kW at some SOC (V_oc^2 / (4 R_dis) of the pack)",
      num(best, 3) + " W at most, at " + t.where(ib) + " (V_oc " + num(voc[ib], 4) + " V, R_dis " +
          num(rd[ib], 4) + " ohm)",
      "check the column order (" + columns + "): voltages in V, resistances in ohm (not milliohm)");
}

inline BatteryElectric read_battery(const Node& n) {
  n.object({"cells_in_series", "cells_in_parallel", "capacity_Ah", "charge_efficiency",
            "max_discharge_A", "max_charge_A", "tables"});
  const double s =
      n.has("cells_in_series") ? static_cast<double>(n.at("cells_in_series").count(1, 10000)) : 1.0;
  const double p = n.has("cells_in_parallel")
                       ? static_cast<double>(n.at("cells_in_parallel").count(1, 10000))
                       : 1.0;
  CsvTable t = columns_table(n.at("tables"), {"soc", "voc_V", "r_dis_ohm", "r_chg_ohm"});
  t.require(
      "soc", [](double v) { return v >= -0.5 && v <= 1.5; },
      "SOC values as fractions (0 to 1, a table reaching a little beyond)",
      "the SOC is a fraction, not a percentage");
  BatteryElectric::require_battery_values(t);  // (the values as written, before the scaling)
  if (s != 1.0 || p != 1.0) {
    const std::size_t cv = t.column("voc_V"), cd = t.column("r_dis_ohm"),
                      cc = t.column("r_chg_ohm");
    for (auto& r : t.rows) {
      r[cv] *= s;
      r[cd] = r[cd] * s / p;
      r[cc] = r[cc] * s / p;
    }
  }
  BatteryElectric b = BatteryElectric::from_table(t);
  check_pack_power(n.at("tables"), t, t.values("voc_V"), t.values("r_dis_ohm"),
                   "soc, voc_V, r_dis_ohm, r_chg_ohm");
  // a traction pack has at most a few hundred cells of at most ~5 V: above 2 kV the table is in
  // mV, or a pack's table was multiplied by cells_in_series again
  for (double v : b.open_circuit_V.values())
    if (!(v <= 2000))
      n.at("tables").fail(
          "a pack open-circuit voltage of at most 2000 V (voc_V x cells_in_series)",
          dpems::detail::num(v) + " V",
          s != 1.0 ? "give the table per cell with cells_in_series, or per pack without it; "
                     "voltages are in V, not mV"
                   : "voltages are in V, not mV");
  b.capacity_As =
      n.at("capacity_Ah").number(0, 1e4, "Ah", true, "the capacity is in Ah") * p * 3600.0;
  b.charge_efficiency =
      n.at("charge_efficiency").number(0, 1, "", true, "a ratio, not a percentage");
  b.max_discharge_A = n.at("max_discharge_A").number(0, 1e5, "A", true);
  b.max_charge_A = n.at("max_charge_A").number(0, 1e5, "A", true, "a magnitude: give it > 0");
  return b;
}

/// The highest open-circuit voltage of a pack's table.
inline double max_voc(const BatteryElectric& b) {
  double v = 0;
  for (double x : b.open_circuit_V.values()) v = std::max(v, x);
  return v;
}
inline double max_voc(const BatteryElectricByTemp& b) {
  double v = 0;
  for (double t : b.open_circuit_V.x_axis().points())
    for (double soc : b.open_circuit_V.y_axis().points()) v = std::max(v, b.open_circuit_V(t, soc));
  return v;
}

/// A pack that would outweigh the vehicle is a unit slip: at 250 Wh/kg (above today's best
/// traction packs) its energy at the highest V_oc needs more mass than the whole vehicle has.
inline void check_pack_energy(const Node& n, double capacity_As, double max_voc_V,
                              double vehicle_kg) {
  const double kwh = capacity_As / 3600.0 * max_voc_V / 1000.0, max_kwh = 0.25 * vehicle_kg;
  if (kwh > max_kwh)
    n.at("capacity_Ah")
        .fail("a pack lighter than the vehicle: at most " + dpems::detail::num(max_kwh) +
                  " kWh for its " + dpems::detail::num(vehicle_kg) + " kg (at 250 Wh/kg)",
              dpems::detail::num(kwh) + " kWh (capacity_Ah x cells_in_parallel x the highest V_oc)",
              "capacity_Ah is the capacity of one cell in Ah, not mAh or Wh");
}

inline BatteryElectricByTemp read_temp_pack(const Node& n) {
  n.object({"cell_table", "cells_in_series", "cells_in_parallel", "capacity_Ah",
            "charge_efficiency", "max_discharge_A", "max_charge_A", "resistance_columns"});
  std::string rd = "r_dis_15Ah_ohm", rc = "r_chg_15Ah_ohm";
  if (n.has("resistance_columns")) {
    const Node r = n.at("resistance_columns");
    r.object({"discharge", "charge"});
    rd = r.at("discharge").string();
    rc = r.at("charge").string();
  }
  const int cells = static_cast<int>(n.at("cells_in_series").count(1, 10000));
  // strings in parallel, as the reference pack's `cells_in_parallel`: R / p, capacity x p
  const double par = n.has("cells_in_parallel")
                         ? static_cast<double>(n.at("cells_in_parallel").count(1, 10000))
                         : 1.0;
  CsvTable ct = columns_table(n.at("cell_table"), {"temp_C", "soc", "voc_V", rd, rc});
  ct.require(
      "temp_C", [](double v) { return v >= -80 && v <= 150; },
      "cell temperatures in deg C (-80 to 150)", "the temperature is in deg C, not K");
  ct.require(
      "soc", [](double v) { return v >= -0.5 && v <= 1.5; },
      "SOC values as fractions (0 to 1, a table reaching a little beyond)",
      "the SOC is a fraction, not a percentage");
  if (par != 1.0) {
    const std::size_t cd = ct.column(rd), cc = ct.column(rc);
    for (auto& r : ct.rows) r[cd] /= par, r[cc] /= par;
  }
  BatteryElectricByTemp b = BatteryElectricByTemp::from_table(ct, cells, rd, rc);
  {
    std::vector<double> voc = ct.values("voc_V"), r = ct.values(rd);
    for (std::size_t i = 0; i < voc.size(); ++i) voc[i] *= cells, r[i] *= cells;
    check_pack_power(n.at("cell_table"), ct, voc, r, "temp_C, soc, voc_V, " + rd + ", " + rc);
  }
  b.capacity_As =
      n.at("capacity_Ah").number(0, 1e4, "Ah", true, "the capacity is in Ah") * par * 3600.0;
  b.charge_efficiency = n.at("charge_efficiency").number(0, 1, "", true, "a ratio");
  b.max_discharge_A = n.at("max_discharge_A").number(0, 1e5, "A", true);
  b.max_charge_A = n.at("max_charge_A").number(0, 1e5, "A", true);
  return b;
}

/// The battery's thermal mass: below the vehicle's (a heavier one was written in g), and at least
/// 10 g per cell of `battery` (cells_in_series x cells_in_parallel; the smallest cells weigh about
/// 15 g): a trial's 84s2p pack of 0.018 kg (kg written per tonne) heated to 171 degC in study B,
/// reported optimal.
inline void check_battery_mass(const Node& thermal, double battery_kg, double vehicle_kg,
                               const Node& battery) {
  using dpems::detail::num;
  if (!(battery_kg < vehicle_kg))
    thermal.at("mass_kg").fail("a battery lighter than the vehicle's " + num(vehicle_kg) + " kg",
                               num(battery_kg) + " kg", "the mass is in kg, not g");
  const auto count = [&](const char* key) {
    return battery.has(key) ? static_cast<double>(battery.at(key).count(1, 10000)) : 1.0;
  };
  const double cells = count("cells_in_series") * count("cells_in_parallel");
  if (battery_kg < 0.01 * cells)
    thermal.at("mass_kg").fail(
        "a thermal mass of at least 10 g per cell (" + num(cells) +
            (cells == 1 ? " cell" : " cells") + " in /battery: " + num(0.01 * cells) + " kg)",
        num(battery_kg) + " kg",
        "the mass is the pack's, in kg (not per cell, nor in kg per tonne of vehicle)");
}

inline BatteryThermal read_thermal(const Node& n) {
  n.object({"mass_kg", "specific_heat_J_per_kgK", "heat_transfer_W_per_m2K", "channel_area_m2",
            "air_flow_m3_s", "air_density_kg_m3", "air_specific_heat_J_per_kgK", "inlet_temp_C"});
  BatteryThermal t;
  t.mass_kg = n.at("mass_kg").number(0, 1e5, "kg", true);
  // (below 100 J/(kg K) no solid or gas: a value in kJ/(kg K))
  const std::string kJ = "the specific heat is in J/(kg K), not kJ/(kg K)";
  t.specific_heat_J_per_kgK =
      n.at("specific_heat_J_per_kgK").number(100, 1e5, "J/(kg K)", false, kJ);
  t.heat_transfer_W_per_m2K = n.at("heat_transfer_W_per_m2K").number(0, 1e5, "W/(m^2 K)", true);
  t.channel_area_m2 = n.at("channel_area_m2").number(0, 100, "m^2", true);
  // (the reference pack's channels take 0.002 m^3/s each; 72 is m^3/h read as m^3/s)
  const auto q = n.at("air_flow_m3_s")
                     .numbers(2, 0, 10, "m^3/s",
                              "the flows are in m^3/s, not m^3/h (divide by 3600) or l/s "
                              "(divide by 1000)");
  if (q.size() != 2)
    n.at("air_flow_m3_s").fail("2 flows (one per channel)", std::to_string(q.size()), "");
  for (std::size_t i = 0; i < 2; ++i)
    if (!(q[i] > 0))
      n.at("air_flow_m3_s")[i].fail("a flow > 0 m^3/s", dpems::detail::num(q[i]), "");
  t.air_flow_m3_s = {q[0], q[1]};
  t.air_density_kg_m3 = n.at("air_density_kg_m3").number(0, 10, "kg/m^3", true);
  t.air_specific_heat_J_per_kgK =
      n.at("air_specific_heat_J_per_kgK").number(100, 1e5, "J/(kg K)", false, kJ);
  const auto th = n.at("inlet_temp_C").numbers(2, -100, 200, "deg C");
  if (th.size() != 2)
    n.at("inlet_temp_C").fail("2 temperatures (one per channel)", std::to_string(th.size()), "");
  t.inlet_temp_C = {th[0], th[1]};
  return t;
}

inline void read_axis(const Node& n, double lo, double hi, const std::string& unit, double& a,
                      double& b, std::size_t& points, const std::string& hint = "") {
  n.object({"min", "max", "points"});
  a = n.at("min").number(lo, hi, unit, false, hint);
  b = n.at("max").number(lo, hi, unit, false, hint);
  if (!(b > a))
    n.at("max").fail("max > min (" + dpems::detail::num(a) + ")", dpems::detail::num(b), "");
  points = n.at("points").count(2, 1'000'000);
}

inline VehicleSettings read_settings(const Node& root, bool thermal) {
  VehicleSettings s;
  const Node g = root.at("grids");
  g.object({"soc", "temperature_C", "control_points"});
  const std::string fraction = "the SOC is a fraction (0.55), not a percentage";
  read_axis(g.at("soc"), 0, 1, "", s.soc_lo, s.soc_hi, s.soc_points, fraction);
  if (thermal || g.has("temperature_C"))
    read_axis(g.at("temperature_C"), -100, 200, "deg C", s.temp_lo_C, s.temp_hi_C, s.temp_points);
  s.control_points = g.at("control_points").count(2, 1'000'000);
  const Node i = root.at("initial");
  i.object({"soc", "temperature_C"});
  s.soc0 = i.at("soc").number(0, 1, "", false, fraction);
  if (thermal || i.has("temperature_C"))
    s.temp0_C = i.at("temperature_C").number(-100, 200, "deg C");
  const Node t = root.at("targets");
  t.object({"soc", "temperature_C"});
  std::tie(s.soc_final_lo, s.soc_final_hi) = t.at("soc").range(0, 1, "", fraction);
  if (thermal || t.has("temperature_C"))
    std::tie(s.temp_final_lo_C, s.temp_final_hi_C) =
        t.at("temperature_C").range(-100, 200, "deg C");
  if (root.has("fuel_density_kg_per_l"))
    s.fuel_density_kg_per_l = root.at("fuel_density_kg_per_l").number(0, 2, "kg/L", true);
  return s;
}

inline GenSet read_genset(const Node& n) {
  if (n.has("fuel_table") && n.has("operating_line"))
    n.at("operating_line")
        .fail("one of fuel_table or operating_line, not both",
              "both (the genset's fuel rate either from a table or along an engine and "
              "generator's best operating line)",
              "remove one of them");
  if (n.has("fuel_table")) {
    n.object({"fuel_table"});
    const CsvTable t = columns_table(n.at("fuel_table"), {"power_W", "fuel_rate_kg_s"});
    const std::vector<double> p = t.values("power_W");
    const double top = p.empty() ? 0.0 : *std::max_element(p.begin(), p.end());
    if (!(top >= 1000))  // a traction genset delivers kW
      n.at("fuel_table")
          .fail("a genset that delivers at least 1000 W at its largest power_W",
                dpems::detail::num(top) + " W",
                top < 1 ? "these look like fuel rates: check the column order, power_W then "
                          "fuel_rate_kg_s"
                        : "power_W is in W, not kW");
    const std::vector<double> f = t.values("fuel_rate_kg_s");
    // fuel against power as a hydrocarbon fuel allows it (lower heating values 27-50 MJ/kg:
    // ethanol to methane): more power takes more fuel, at an efficiency below 100 %, and the
    // top power at one of 2 % or more (fuel rates in g/s give 0.04 %)
    std::vector<std::size_t> order(p.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(),
              [&](std::size_t a, std::size_t b) { return p[a] < p[b]; });
    for (std::size_t i = 0; i < order.size(); ++i) {
      const std::size_t r = order[i];
      if (i > 0 && f[r] < f[order[i - 1]])
        n.at("fuel_table")
            .fail("fuel rates that do not fall as the power rises (" +
                      dpems::detail::num(f[order[i - 1]]) + " kg/s at " +
                      dpems::detail::num(p[order[i - 1]]) + " W)",
                  dpems::detail::num(f[r]) + " kg/s at " + dpems::detail::num(p[r]) + " W (" +
                      t.where(r) + ")",
                  "check that each power_W pairs with the fuel_rate_kg_s at its position (the "
                  "rows are read sorted by power), and the column order: power_W, "
                  "fuel_rate_kg_s");
      if (p[r] > 0 && !(f[r] * 50e6 >= p[r]))
        n.at("fuel_table")
            .fail("a fuel rate of at least power / 50 MJ/kg (an efficiency below 100 %)",
                  dpems::detail::num(f[r]) + " kg/s at " + dpems::detail::num(p[r]) + " W (" +
                      t.where(r) + ")",
                  "the fuel rate is in kg/s, not g/s or kg/h");
    }
    const std::size_t rt = order.back();
    if (f[rt] > 0 && !(p[rt] / (f[rt] * 27e6) >= 0.02))
      n.at("fuel_table")
          .fail(
              "a genset at least 2 % efficient at its largest power for any hydrocarbon "
              "fuel (27-50 MJ/kg)",
              dpems::detail::num(100 * p[rt] / (f[rt] * 42.5e6), 2) +
                  " % with gasoline's 42.5 MJ/kg (" + dpems::detail::num(f[rt]) + " kg/s at " +
                  dpems::detail::num(p[rt]) + " W)",
              "the fuel rate is in kg/s, not g/s");
    return GenSet::from_table(p, f, t.source + " (genset fuel table)");
  }
  n.object({"operating_line"});
  const Node o = n.at("operating_line");
  o.object({"engine", "generator", "points", "speed_steps", "min_power_W"});
  const Engine e = read_engine(o.at("engine"), false);
  const Motor gen = read_motor(o.at("generator"));
  const std::size_t points = o.has("points") ? o.at("points").count(2, 10000) : 51;
  const std::size_t steps = o.has("speed_steps") ? o.at("speed_steps").count(2, 100000) : 400;
  // (a traction genset's smallest power is in kW: below 100 W it was written in kW)
  const double pmin =
      o.has("min_power_W")
          ? o.at("min_power_W").number(100, 1e7, "W", false, "min_power_W is in W, not kW")
          : 1000.0;
  return GenSet::operating_line(e, gen, points, steps, pmin, o.context().file + ": " + o.pointer());
}
}  // namespace detail

/// The total ratio of each gear (engine speed / wheel speed): `ratios`, times the optional
/// `final_drive_ratio`, each > 0 and the lowest gear's at least 1.
inline std::vector<double> read_ratios(const detail::Node& t) {
  std::vector<double> ratios = t.at("ratios").numbers(1, 0, 1000, "");
  for (std::size_t i = 0; i < ratios.size(); ++i)
    if (!(ratios[i] > 0))
      t.at("ratios")[i].fail("a ratio > 0", "0", "gear 0 (clutch open) is implicit");
  // optional: gearbox ratios and a final drive given apart (total = ratio x final drive)
  if (t.has("final_drive_ratio")) {
    const double f = t.at("final_drive_ratio").number(0, 100, "", true, "");
    for (double& r : ratios) r *= f;
  }
  // a road vehicle's engine turns faster than its wheels in first gear (the reference: 17):
  // ratios all below 1 were written wheel turns per engine turn
  const double top = *std::max_element(ratios.begin(), ratios.end());
  if (!(top >= 1))
    t.at("ratios").fail(
        "ratios as engine speed / wheel speed, above 1 in the lowest gear (the reference: 17 "
        "down to 3.5)",
        std::string("every total ratio below 1, at most ") + dpems::detail::num(top, 4) +
            (t.has("final_drive_ratio") ? " (with final_drive_ratio)" : ""),
        "give engine turns per wheel turn, the inverse of each: 1 / " + dpems::detail::num(top, 4) +
            " = " + dpems::detail::num(1 / top, 4));
  return ratios;
}

/// The gears of cycles without them: `shift_rule` of the transmission node `t`, either
/// `upshift_mps` (one speed per upshift, increasing) or `upshift_engine_rad_s` (the rule made
/// from the ratios at that engine speed), and an optional `downshift_factor`; without it,
/// `ShiftRule::from_ratios` at its default engine speed.
inline ShiftRule read_shift_rule(const detail::Node& t, const std::vector<double>& ratios,
                                 double wheel_radius_m) {
  const std::size_t gears = ratios.size();
  // gear 1 is the lowest (largest ratio), in every shift rule: a list from the top down, given
  // with upshift speeds, drove off in the tallest gear and blamed the torque limits
  for (std::size_t g = 1; g < gears; ++g)
    if (!(ratios[g] < ratios[g - 1]))  // (the values as written, without the final drive)
      t.at("ratios")[g].fail("ratios that decrease from gear 1 up (gear " + std::to_string(g + 1) +
                                 " below gear " + std::to_string(g) + "'s " +
                                 detail::shown_json(t.at("ratios")[g - 1].value()) + ")",
                             detail::shown_json(t.at("ratios")[g].value()),
                             "list the gears from the lowest (largest ratio) up: gear 1 first");
  if (!t.has("shift_rule")) return ShiftRule::from_ratios(ratios, wheel_radius_m);
  const detail::Node n = t.at("shift_rule");
  n.object({"upshift_mps", "upshift_engine_rad_s", "downshift_factor"});
  if (n.has("upshift_mps") == n.has("upshift_engine_rad_s"))
    n.fail("either upshift_mps or upshift_engine_rad_s", n.has("upshift_mps") ? "both" : "neither",
           "");
  ShiftRule r;
  if (n.has("upshift_engine_rad_s")) {
    r = ShiftRule::from_ratios(ratios, wheel_radius_m,
                               n.at("upshift_engine_rad_s").number(0, 2000, "rad/s", true));
  } else {
    const detail::Node u = n.at("upshift_mps");
    r.upshift_mps = u.numbers(0, 0, 150, "m/s");
    r.max_gear = static_cast<int>(gears);
    if (r.upshift_mps.size() != gears - 1)
      u.fail(std::to_string(gears - 1) + " upshift speeds (one per upshift of the " +
                 std::to_string(gears) + " gears)",
             std::to_string(r.upshift_mps.size()),
             "give one per gear change, or remove shift_rule to derive it from the ratios");
    for (std::size_t g = 0; g < r.upshift_mps.size(); ++g)
      if (!(r.upshift_mps[g] > (g ? r.upshift_mps[g - 1] : 0.0)))
        u[g].fail("speeds > 0 that increase from gear 1 up", dpems::detail::num(r.upshift_mps[g]),
                  "the n-th speed is where gear n shifts up to gear n + 1: each above the one "
                  "before");
  }
  if (n.has("downshift_factor"))
    r.downshift_factor = n.at("downshift_factor").number(0, 1, "", true, "a share, e.g. 0.8");
  return r;
}

namespace detail {
/// "an empty file" or "a file of white space only" when `text` is one (the parser's "unexpected
/// end of input; expected '[', '{', or a literal" said little), else nullptr. Vehicle and sweep
/// files.
inline const char* blank_file(std::string_view text) noexcept {
  if (text.find_first_not_of(" \t\r\n") != std::string_view::npos) return nullptr;
  return text.empty() ? "an empty file" : "a file of white space only";
}
/// The hint for a blank_file, before the file to start from.
inline constexpr const char* blank_file_hint =
    "check the path and the file's content (an interrupted copy or save?)";

/// The JSON object of a vehicle file: refuses UTF-16 or binary text, a syntax error (naming a
/// CSV passed in its place) and a document that is not an object.
inline json vehicle_json(std::string_view text, const std::string& path) {
  if (text.substr(0, 2) == "\xFF\xFE" || text.substr(0, 2) == "\xFE\xFF" ||
      text.substr(0, 256).find('\0') != std::string_view::npos)
    dpems::detail::fail_input(path, "a JSON document in UTF-8 or ASCII",
                              "a UTF-16 or binary file (NUL bytes or a UTF-16 byte order mark)",
                              "save the file as UTF-8");
  if (const char* blank = blank_file(text))
    dpems::detail::fail_input(
        path, "a JSON document (the vehicle's keys)", blank,
        std::string(blank_file_hint) + "; start from data/vehicles/reference-parallel-hev.json");
  json j;
  try {
    j = parse_json_unique_keys<json>(text, path);
  } catch (const json::exception& e) {  // a syntax error, or a number beyond a double's range
    const auto first = text.find_first_not_of(" \t\r\n");
    const bool csv =
        first != std::string_view::npos && text[first] != '{' &&
        text.substr(first, text.find('\n', first) - first).find(',') != std::string_view::npos;
    dpems::detail::fail_input(
        path, "a JSON document", json_error_text(e),
        csv ? "a vehicle file is a JSON object, {...}; this file's first line reads as a CSV "
              "header: pass a cycle with --cycle, a vehicle file with --vehicle"
            : json_error_hint(e));
  }
  if (!j.is_object())
    dpems::detail::fail_input(path + ": /", "a JSON object (the vehicle's keys)", type_name(j),
                              "a vehicle file is one object: {\"format\": ..., \"architecture\": "
                              "...}; start from data/vehicles/reference-parallel-hev.json");
  return j;
}
}  // namespace detail

/// Parses a vehicle description from JSON text; `path` names it in messages and is the base of
/// relative map paths. `mat` reads maps from MATLAB files (may be empty).
inline VehicleFile parse_vehicle_file(std::string_view text, const std::string& path,
                                      const ArrayReader& mat = {}) {
  using namespace detail;
  Context c;
  c.file = path;
  const auto slash = path.find_last_of('/');
  c.dir = slash == std::string::npos ? "" : path.substr(0, slash);
  c.reader = &mat;
  VehicleFile v;
  c.files = &v.files;
  const json j = detail::vehicle_json(text, path);
  const Node root(j, "", c);
  v.path = path;
  const std::string arch = root.at("architecture").string();
  if (arch == "parallel") {
    root.object({"format", "version", "name", "description", "architecture", "vehicle",
                 "transmission", "engine", "motor", "battery", "battery_temperature_dependent",
                 "thermal", "grids", "initial", "targets", "fuel_density_kg_per_l"});
  } else if (arch == "series") {
    root.object({"format", "version", "name", "description", "architecture", "vehicle",
                 "final_drive", "motor", "genset", "auxiliary_power_W", "battery", "thermal",
                 "grids", "initial", "targets", "fuel_density_kg_per_l"});
  } else {
    root.at("architecture")
        .fail("\"parallel\" or \"series\"", shown_json(root.at("architecture").value()), "");
  }
  if (root.at("format").string() != "dpems-vehicle")
    root.at("format").fail("\"dpems-vehicle\"", shown_json(root.at("format").value()),
                           "is this a dpems vehicle file?");
  if (root.at("version").count(1, 1000) != 1)
    root.at("version").fail("version 1", shown_json(root.at("version").value()),
                            "this dpems reads version 1 of the schema");
  v.architecture = arch;
  if (root.has("name")) v.name = root.at("name").string();
  if (root.has("description")) (void)root.at("description").string();
  if (arch == "parallel") {
    ParallelHev& h = v.parallel;
    h.vehicle = read_vehicle(root.at("vehicle"));
    const Node t = root.at("transmission");
    t.object({"ratios", "efficiency", "final_drive_ratio", "shift_rule"});
    h.transmission.ratios = read_ratios(t);
    h.transmission.efficiency =
        t.at("efficiency").number(0, 1, "", true, "a ratio, not a percentage");
    v.shift_rule = read_shift_rule(t, h.transmission.ratios, h.vehicle.wheel_radius_m);
    h.engine = read_engine(root.at("engine"), true);
    h.motor = read_motor(root.at("motor"));
    h.battery = read_battery(root.at("battery"));
    check_pack_energy(root.at("battery"), h.battery.capacity_As, max_voc(h.battery),
                      h.vehicle.mass_kg);
    h.thermal = read_thermal(root.at("thermal"));
    check_battery_mass(root.at("thermal"), h.thermal.mass_kg, h.vehicle.mass_kg,
                       root.at("battery"));
    if (root.has("battery_temperature_dependent")) {
      const BatteryElectricByTemp tp = read_temp_pack(root.at("battery_temperature_dependent"));
      check_pack_energy(root.at("battery_temperature_dependent"), tp.capacity_As, max_voc(tp),
                        h.vehicle.mass_kg);
      v.temperature_dependent_pack = tp;
    }
  } else {
    SeriesHev& h = v.series;
    h.vehicle = read_vehicle(root.at("vehicle"));
    const Node fd = root.at("final_drive");
    fd.object({"ratio", "efficiency"});
    h.final_drive_ratio = fd.at("ratio").number(0, 1000, "", true);
    // (a reduction gear: the motor turns faster than the wheels, as every traction drive does)
    if (h.final_drive_ratio < 1)
      fd.at("ratio").fail("a ratio of motor speed to wheel speed, at least 1",
                          dpems::detail::num(h.final_drive_ratio),
                          "written the other way round (wheel turns per motor turn)? 1 / " +
                              dpems::detail::num(h.final_drive_ratio) + " = " +
                              dpems::detail::num(1 / h.final_drive_ratio, 4));
    h.final_drive_efficiency = fd.at("efficiency").number(0, 1, "", true, "a ratio");
    h.motor = read_motor(root.at("motor"));
    h.genset = read_genset(root.at("genset"));
    if (root.has("auxiliary_power_W")) {
      const Node a = root.at("auxiliary_power_W");
      h.auxiliary_power_W = a.number(0, 1e6, "W");
      if (h.auxiliary_power_W > 0 && h.auxiliary_power_W < 10)  // lights alone draw more
        a.fail("0 W (none) or an auxiliary load of at least 10 W",
               dpems::detail::num(h.auxiliary_power_W) + " W", "the power is in W, not kW");
    }
    h.battery = read_battery(root.at("battery"));
    check_pack_energy(root.at("battery"), h.battery.capacity_As, max_voc(h.battery),
                      h.vehicle.mass_kg);
    h.thermal = read_thermal(root.at("thermal"));
    check_battery_mass(root.at("thermal"), h.thermal.mass_kg, h.vehicle.mass_kg,
                       root.at("battery"));
  }
  v.settings = read_settings(root, true);
  return v;
}

/// Reads and parses a vehicle file (at most 16 MiB; see `parse_vehicle_file`).
inline VehicleFile load_vehicle_file(const std::string& path, const ArrayReader& mat = {}) {
  return parse_vehicle_file(read_text_file(path, std::size_t{16} << 20), path, mat);
}

}  // namespace dpems::hev
