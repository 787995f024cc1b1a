#pragma once
/// \file hev/mat.hpp
/// MATLAB .mat files (v4, v5 and, when libmatio was built with HDF5 as Debian's is, v7.3)
/// through libmatio: numeric variables, drive cycles (DPM's `speed_vector`,
/// `acceleration_vector`, `gearnumber_vector`, or a time/speed trace) and an `ArrayReader` for
/// the maps of vehicle files. Optional: only code that includes this header needs
/// `<matio.h>` and must link `-lmatio` (Debian `libmatio-dev`).

#include <matio.h>
#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "dpems/error.hpp"
#include "dpems/hev/csv.hpp"
#include "dpems/hev/cycle.hpp"
#include "dpems/hev/vehicle_file.hpp"

namespace dpems::hev {

namespace detail {
/// Closes a mat_t on scope exit.
struct File {
  mat_t* m = nullptr;
  ~File() {
    if (m) Mat_Close(m);
  }
};
/// Frees a matvar_t on scope exit.
struct Var {
  matvar_t* v = nullptr;
  ~Var() {
    if (v) Mat_VarFree(v);
  }
};
extern "C" inline void quiet_log(int, char*) {}

/// Opens a MATLAB file for reading: a regular file (no FIFO or device is opened), or an error.
inline void open(File& f, const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    dpems::detail::fail_input(
        path, "a readable MATLAB file",
        std::string("one that cannot be opened (") + std::strerror(errno) + ")",
        path.empty() || path[0] == '/'
            ? "check the path"
            : "check the path (it is relative to the working directory)");
  if (!S_ISREG(st.st_mode))
    dpems::detail::fail_input(path, "a regular file", "not a regular file",
                              "pass the path of a .mat file; pipes and devices are not read");
  Mat_LogInitFunc("dpems", quiet_log);  // matio's own messages would go to stderr
  f.m = Mat_Open(path.c_str(), MAT_ACC_RDONLY);
  if (!f.m)
    dpems::detail::fail_input(path, "a MATLAB file (v4, v5 or v7.3)", "a file matio cannot open",
                              "save it from MATLAB with save(..., '-v7') or '-v7.3'");
}

/// Names of the variables in an open file.
inline std::vector<std::string> names(File& f) {
  std::vector<std::string> out;
  Mat_Rewind(f.m);
  while (matvar_t* v = Mat_VarReadNextInfo(f.m)) {
    if (v->name) out.emplace_back(v->name);
    Mat_VarFree(v);
  }
  Mat_Rewind(f.m);
  return out;
}

template <class T>
void convert(const void* data, std::size_t n, std::vector<double>& out) {
  const T* p = static_cast<const T*>(data);
  for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<double>(p[i]);
}

inline NumericArray read(File& f, const std::string& path, const std::string& name) {
  Var v;
  v.v = Mat_VarRead(f.m, name.c_str());
  if (!v.v) {
    std::string have;
    for (const auto& n : names(f)) have += (have.empty() ? "" : ", ") + detail::shown(n);
    if (have.size() > 400) have = have.substr(0, 400) + " ...";
    dpems::detail::fail_input(
        path, "a variable named '" + detail::shown(name) + "'",
        have.empty() ? "no variables" : "variables " + have,
        "name the variable: for a cycle with phev_study --mat-speed, --mat-time, ...; for a "
        "map of a vehicle file in the map's \"variables\" entry (docs/vehicle-files.md)");
  }
  const std::string where = path + " variable '" + name + "'";
  if (v.v->isComplex)
    dpems::detail::fail_input(where, "real numbers", "a complex array", "save the real part");
  if (v.v->rank != 2)
    dpems::detail::fail_input(where, "a vector or matrix", std::to_string(v.v->rank) + "-D array",
                              "");
  NumericArray a;
  a.rows = v.v->dims[0];
  a.cols = v.v->dims[1];
  const std::size_t n = a.rows * a.cols;
  std::vector<double> col(n);
  const void* d = v.v->data;
  if (n > 0 && !d) dpems::detail::fail_input(where, "numeric data", "an empty variable", "");
  switch (v.v->class_type) {
    case MAT_C_DOUBLE:
      convert<double>(d, n, col);
      break;
    case MAT_C_SINGLE:
      convert<float>(d, n, col);
      break;
    case MAT_C_INT8:
      convert<std::int8_t>(d, n, col);
      break;
    case MAT_C_UINT8:
      convert<std::uint8_t>(d, n, col);
      break;
    case MAT_C_INT16:
      convert<std::int16_t>(d, n, col);
      break;
    case MAT_C_UINT16:
      convert<std::uint16_t>(d, n, col);
      break;
    case MAT_C_INT32:
      convert<std::int32_t>(d, n, col);
      break;
    case MAT_C_UINT32:
      convert<std::uint32_t>(d, n, col);
      break;
    case MAT_C_INT64:
      convert<std::int64_t>(d, n, col);
      break;
    case MAT_C_UINT64:
      convert<std::uint64_t>(d, n, col);
      break;
    default:
      dpems::detail::fail_input(where, "a numeric array (double, single or integer)",
                                "a variable of another class (struct, cell, char, sparse, ...)",
                                "store the data as a plain numeric vector or matrix");
  }
  // MATLAB stores column-major; NumericArray is row-major
  a.values.resize(n);
  for (std::size_t i = 0; i < a.rows; ++i)
    for (std::size_t j = 0; j < a.cols; ++j) a.values[i * a.cols + j] = col[j * a.rows + i];
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(a.values[i]))
      dpems::detail::fail_input(where, "finite values",
                                "a non-finite value at element " + std::to_string(i + 1),
                                "replace NaN/inf entries");
  return a;
}

inline bool has(const std::vector<std::string>& names, const std::string& n) {
  for (const auto& x : names)
    if (x == n) return true;
  return false;
}
/// Variable `n` of the open file `f` (named `path` in messages) as a vector (1 x n or n x 1).
inline std::vector<double> read_vector(File& f, const std::string& path, const std::string& n) {
  const NumericArray a = read(f, path, n);
  if (a.rows != 1 && a.cols != 1)
    dpems::detail::fail_input(path + " variable '" + n + "'", "a vector (1 x n or n x 1)",
                              std::to_string(a.rows) + " x " + std::to_string(a.cols), "");
  return a.values;
}

/// Refuses a road profile beside a cycle (a variable named like a grade, slope, altitude or
/// elevation that is not flat): the models drive a flat road (a CSV column is refused too).
inline void check_flat_road(File& f, const std::string& path,
                            const std::vector<std::string>& vars) {
  for (const auto& n : vars) {
    std::string lower = n;
    for (auto& ch : lower) ch = static_cast<char>(ch >= 'A' && ch <= 'Z' ? ch - 'A' + 'a' : ch);
    if (lower.find("grade") == std::string::npos && lower.find("slope") == std::string::npos &&
        lower.find("altitude") == std::string::npos && lower != "alt" &&
        lower.rfind("alt_", 0) != 0 && lower.find("elev") == std::string::npos)
      continue;
    const NumericArray g = read(f, path, n);
    bool flat = true;
    for (const double x : g.values) flat = flat && (x == g.values.front());
    if (lower.find("grade") != std::string::npos || lower.find("slope") != std::string::npos)
      flat = flat && (g.values.empty() || g.values.front() == 0);
    if (!flat)
      dpems::detail::fail_input(
          path + " variable '" + n + "'", "a cycle on a flat road (no grade or altitude)",
          "a road profile that is not flat",
          "the vehicle models have no road grade: a flat road is all they drive; save the "
          "cycle without '" +
              n + "' to run it flat");
  }
}

/// The first of `candidates` present in the file, or "".
inline std::string pick(const std::vector<std::string>& names,
                        std::initializer_list<const char*> candidates) {
  for (const char* c : candidates)
    if (has(names, c)) return c;
  return "";
}
}  // namespace detail

/// Reads numeric variable `name` of MATLAB file `path` (double, single or integer; real; 2-D)
/// as a row-major array. Throws InvalidInput naming the file, the variable and, when it is
/// missing, the variables the file has.
inline NumericArray read_mat_array(const std::string& path, const std::string& name) {
  detail::File f;
  detail::open(f, path);
  return detail::read(f, path, name);
}

/// Reads a vector variable (1 x n or n x 1).
inline std::vector<double> read_mat_vector(const std::string& path, const std::string& name) {
  detail::File f;
  detail::open(f, path);
  return detail::read_vector(f, path, name);
}

/// An `ArrayReader` for vehicle files (maps given as {"file": "x.mat", ...}).
inline ArrayReader mat_array_reader() { return read_mat_array; }

/// Variable names of a MATLAB drive cycle; an empty name means "recognise it".
struct MatCycleNames {
  std::string time;   ///< time trace (s): time_s, time, t
  std::string speed;  ///< speed (m/s): speed_vector, speed_mps, speed, v
  std::string accel;  ///< per-stage acceleration (m/s^2): acceleration_vector, accel_mps2
  std::string gear;   ///< per-stage gear: gearnumber_vector, gear
  double dt_s = 0.0;  ///< stage duration of a per-stage cycle; 0 = variable dt_s or Ts, else 1 s
  StageSpeed stage_speeds = StageSpeed::mean;  ///< what a per-stage cycle's speeds are
};

namespace detail {
/// A DPM-style per-stage cycle of a MATLAB file: the speeds `v` (variable `speed`), the
/// accelerations of variable `accel`, the gears (if any) and the stage duration, with the
/// checks of `load_stage_table` (load_mat_cycle).
inline DriveCycle mat_stage_cycle(File& f, const std::string& path,
                                  const std::vector<std::string>& vars, const MatCycleNames& names,
                                  const std::string& speed, const std::vector<double>& v,
                                  const std::string& accel, const std::string& base) {
  const std::vector<double> a = read_vector(f, path, accel);
  if (a.size() != v.size())
    dpems::detail::fail_input(path,
                              "as many accelerations as speeds (" + std::to_string(v.size()) + ")",
                              std::to_string(a.size()) + " in '" + accel + "'", "");
  const std::string gear =
      !names.gear.empty() ? names.gear : pick(vars, {"gearnumber_vector", "gear"});
  std::vector<double> g(v.size(), 1.0);
  if (!gear.empty()) {
    g = read_vector(f, path, gear);
    if (g.size() != v.size())
      dpems::detail::fail_input(path, "as many gears as speeds (" + std::to_string(v.size()) + ")",
                                std::to_string(g.size()) + " in '" + gear + "'", "");
  }
  double dt = names.dt_s;
  if (!(dt > 0)) {
    dt = 1.0;
    const std::string d = pick(vars, {"dt_s", "Ts"});
    if (!d.empty()) {
      const auto x = read_vector(f, path, d);
      if (x.size() != 1 || !(x[0] > 0))
        dpems::detail::fail_input(
            path + " variable '" + d + "'", "one positive stage duration in s",
            x.size() == 1 ? dpems::detail::num(x[0]) : std::to_string(x.size()) + " values", "");
      dt = x[0];
    }
  }
  CsvTable t;
  t.source = path;
  t.header = {"stage", "speed_mps", "accel_mps2", "gear"};
  for (std::size_t i = 0; i < v.size(); ++i) {
    t.rows.push_back({static_cast<double>(i), v[i], a[i], g[i]});
    t.line.push_back(i + 1);
  }
  if (t.rows.empty())
    dpems::detail::fail_input(path + " variable '" + speed + "'", "at least one stage",
                              "an empty vector", "");
  DriveCycle c = stage_table_from_table(t, dt, names.stage_speeds);
  c.name = base;
  c.has_gears = !gear.empty();
  return c;
}
}  // namespace detail

/// Loads a drive cycle from a MATLAB file. With a time variable (and no acceleration) it is a
/// speed trace, discretised as `from_speed_trace` does; otherwise per-stage vectors of speed,
/// acceleration and (optionally) gear, as DPM stores them (`speed_vector`,
/// `acceleration_vector`, `gearnumber_vector`), with the checks of `load_stage_table`.
inline DriveCycle load_mat_cycle(const std::string& path, const MatCycleNames& names = {}) {
  using namespace detail;
  File f;
  open(f, path);
  const std::vector<std::string> vars = detail::names(f);
  const std::string base = path.substr(path.find_last_of('/') + 1);
  const std::string speed =
      !names.speed.empty() ? names.speed : pick(vars, {"speed_vector", "speed_mps", "speed", "v"});
  if (speed.empty()) {
    std::string have;
    for (const auto& n : vars) have += (have.empty() ? "" : ", ") + detail::shown(n);
    dpems::detail::fail_input(path, "a speed variable (speed_vector, speed_mps, speed or v)",
                              have.empty() ? "no variables" : "variables " + have,
                              "name it with phev_study --mat-speed NAME");
  }
  const auto vec = [&](const std::string& n) { return read_vector(f, path, n); };
  const std::string accel =
      !names.accel.empty() ? names.accel : pick(vars, {"acceleration_vector", "accel_mps2"});
  const std::string time = !names.time.empty() ? names.time : pick(vars, {"time_s", "time", "t"});
  // two variables that could each be the one picked: a workspace with two cycles (a trial's
  // file held HWFET as t, v and JN-1015 as time_s, speed_mps; one was run without a word)
  const auto unique = [&](const std::string& given, const std::string& picked,
                          std::initializer_list<const char*> candidates, const char* what,
                          const char* option) {
    if (!given.empty() || picked.empty()) return;
    for (const char* c : candidates)
      if (c != picked && has(vars, c))
        dpems::detail::fail_input(
            path, std::string("one ") + what + " variable",
            "both '" + picked + "' and '" + c + "', either of which could be the cycle's",
            std::string("name the one to use with phev_study ") + option +
                " NAME (MatCycleNames), or save the cycle alone in its own file");
  };
  unique(names.speed, speed, {"speed_vector", "speed_mps", "speed", "v"}, "speed", "--mat-speed");
  unique(names.accel, accel, {"acceleration_vector", "accel_mps2"}, "acceleration", "--mat-accel");
  const std::vector<double> v = vec(speed);
  // chosen names decide; otherwise per-stage vectors win over a time trace (DPM's files)
  const bool trace = names.accel.empty() && !time.empty() && (!names.time.empty() || accel.empty());
  if (trace) unique(names.time, time, {"time_s", "time", "t"}, "time", "--mat-time");
  check_flat_road(f, path, vars);
  if (trace && names.dt_s > 0)
    dpems::detail::fail_input(
        path, "a per-stage cycle for a stage duration (phev_study --mat-dt, MatCycleNames::dt_s)",
        "the time trace '" + time + "', whose times set the step",
        "leave out --mat-dt (or resample the times)");
  if (trace) {
    trace_speeds_are_mean(path, names.stage_speeds);
    return from_speed_trace(vec(time), v, base);
  }
  if (accel.empty())
    dpems::detail::fail_input(path,
                              "a time variable (time_s, time, t) or per-stage accelerations "
                              "(acceleration_vector, accel_mps2)",
                              "only '" + speed + "'", "name them with --mat-time or --mat-accel");
  return detail::mat_stage_cycle(f, path, vars, names, speed, v, accel, base);
}

/// Writes double vectors or matrices (row-major `NumericArray`s) to a new MATLAB file: v5
/// (`MAT_FT_MAT5`) or v7.3 (`MAT_FT_MAT73`, HDF5). Returns false when matio cannot create the
/// file in that version (e.g. v7.3 without HDF5 support). For tests and for users who want to
/// hand cycles to MATLAB tools.
inline bool write_mat(const std::string& path,
                      const std::vector<std::pair<std::string, NumericArray>>& vars,
                      mat_ft version = MAT_FT_MAT5) {
  detail::File f;
  Mat_LogInitFunc("dpems", detail::quiet_log);
  f.m = Mat_CreateVer(path.c_str(), nullptr, version);
  if (!f.m) return false;
  for (const auto& [name, a] : vars) {
    std::vector<double> col(a.rows * a.cols);
    for (std::size_t i = 0; i < a.rows; ++i)
      for (std::size_t j = 0; j < a.cols; ++j) col[j * a.rows + i] = a.values[i * a.cols + j];
    std::size_t dims[2] = {a.rows, a.cols};
    detail::Var v;
    v.v = Mat_VarCreate(name.c_str(), MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, col.data(),
                        MAT_F_DONT_COPY_DATA);
    if (!v.v) return false;
    if (Mat_VarWrite(f.m, v.v, MAT_COMPRESSION_NONE) != 0) return false;
  }
  return true;
}

}  // namespace dpems::hev
