#pragma once
/// \file hev/csv.hpp
/// A strict reader for the numeric CSV files of the domain layer: one header line, then rows of
/// comma-separated finite numbers, all of the header's width. Errors name the file and line.
/// A leading UTF-8 byte order mark is skipped; numbers are plain decimals (no hex floats, inf or
/// nan); values below the smallest normal double are kept as the nearest double (subnormal or 0).
/// Files are read only when they are regular files of at most `csv_max_bytes` (a FIFO, a device
/// such as /dev/zero or a directory is rejected without blocking).

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "dpems/error.hpp"

namespace dpems::hev {

namespace detail {
inline std::string shown(std::string_view s);
}

/// A parsed numeric CSV table.
struct CsvTable {
  std::string source;                     ///< file name (for messages)
  std::vector<std::string> header;        ///< column names
  std::vector<std::vector<double>> rows;  ///< one entry per data line
  std::vector<std::size_t> line;          ///< 1-based line number of each row in the source
  bool text_lines = false;  ///< `line` numbers lines of a text file (else rows of an array)

  /// Index of the named column; throws InvalidInput naming the columns that exist.
  std::size_t column(std::string_view name) const {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return i;
    std::string have;
    for (const auto& h : header) have += (have.empty() ? "" : ", ") + detail::shown(h);
    if (have.size() > 400) have = have.substr(0, 400) + " ...";
    dpems::detail::fail_input(source, std::string("a column named '") + std::string(name) + "'",
                              "columns " + have, "check the header line of the file");
  }
  /// Where row i is, for messages: "file:line" (or "file, row i+1" for a table not read from
  /// a file).
  std::string where(std::size_t i) const {
    return text_lines && i < line.size() ? source + ":" + std::to_string(line[i])
                                         : source + ", row " + std::to_string(i + 1);
  }
  /// Throws InvalidInput naming the file and line, the column and the value of the first row
  /// whose value in column `name` fails `ok`.
  template <class Ok>
  void require(std::string_view name, Ok ok, const std::string& expected,
               const std::string& hint) const {
    const std::size_t c = column(name);
    for (std::size_t i = 0; i < rows.size(); ++i)
      if (!ok(rows[i][c]))
        dpems::detail::fail_input(where(i) + " " + std::string(name), expected,
                                  dpems::detail::num(rows[i][c]), hint);
  }
  /// All values of one column.
  std::vector<double> values(std::string_view name) const {
    const std::size_t c = column(name);
    std::vector<double> v;
    v.reserve(rows.size());
    for (const auto& r : rows) v.push_back(r[c]);
    return v;
  }
};

/// Largest file `read_csv` reads (64 MiB; the bundled files are a few kB).
inline constexpr std::size_t csv_max_bytes = std::size_t{64} << 20;

namespace detail {
/// A cell or name as shown in a message: at most 40 bytes, control and non-ASCII bytes as \xNN,
/// with the full length when it was cut (a 10 MB cell is not echoed whole).
inline std::string shown(std::string_view s) {
  constexpr std::size_t keep = 40;
  std::string o;
  for (std::size_t i = 0; i < s.size() && i < keep; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c >= 0x7f) {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02X", static_cast<unsigned>(c));
      o += b;
    } else {
      o += static_cast<char>(c);
    }
  }
  if (s.size() > keep) o += "... (" + std::to_string(s.size()) + " bytes)";
  return o;
}
/// True for a plain decimal number: [+-] digits [. digits] [e [+-] digits], at least one digit
/// in the mantissa (strtod alone would also take hex floats, inf and nan).
inline bool plain_decimal(std::string_view c) {
  std::size_t i = 0, n = c.size(), digits = 0;
  if (i < n && (c[i] == '+' || c[i] == '-')) ++i;
  while (i < n && c[i] >= '0' && c[i] <= '9') ++i, ++digits;
  if (i < n && c[i] == '.') {
    ++i;
    while (i < n && c[i] >= '0' && c[i] <= '9') ++i, ++digits;
  }
  if (digits == 0) return false;
  if (i < n && (c[i] == 'e' || c[i] == 'E')) {
    ++i;
    if (i < n && (c[i] == '+' || c[i] == '-')) ++i;
    std::size_t ed = 0;
    while (i < n && c[i] >= '0' && c[i] <= '9') ++i, ++ed;
    if (ed == 0) return false;
  }
  return i == n;
}
/// True for nan, inf or infinity in any case, with an optional sign.
inline bool nan_or_inf(std::string_view c) {
  if (!c.empty() && (c[0] == '+' || c[0] == '-')) c.remove_prefix(1);
  std::string l(c);
  for (auto& ch : l) ch = static_cast<char>(ch >= 'A' && ch <= 'Z' ? ch - 'A' + 'a' : ch);
  return l == "nan" || l == "inf" || l == "infinity";
}
inline std::string trim(std::string_view s) {
  std::size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t' || s[a] == '\r')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t' || s[b - 1] == '\r')) --b;
  return std::string(s.substr(a, b - a));
}
inline std::vector<std::string> split(std::string_view line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    std::string cell = trim(line.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    // a quoted cell ("soc", as many spreadsheet programs write the header) is its text
    if (cell.size() >= 2 && cell.front() == '"' && cell.back() == '"')
      cell = trim(std::string_view(cell).substr(1, cell.size() - 2));
    out.push_back(std::move(cell));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}
}  // namespace detail

namespace detail {
/// The checks of a CSV text before its lines: not UTF-16 or binary, not a JSON document (a
/// vehicle file given where a table belongs reads as a one-column header and rows of other
/// lengths: said as what it is). `pos`: after a UTF-8 byte order mark.
inline void check_csv_text(std::string_view text, std::size_t pos, const std::string& source) {
  if (text.substr(0, 2) == "\xFF\xFE" || text.substr(0, 2) == "\xFE\xFF" ||
      text.substr(0, 256).find('\0') != std::string_view::npos)
    dpems::detail::fail_input(source, "a text file in UTF-8 or ASCII",
                              text.substr(0, 2) == "\xFE\xFF" || text.substr(0, 2) == "\xFF\xFE"
                                  ? "a UTF-16 file (its byte order mark)"
                                  : "a file with NUL bytes (UTF-16 or binary)",
                              "save the file as UTF-8 (\"CSV UTF-8\" in spreadsheet programs)");
  if (const auto first = text.find_first_not_of(" \t\r\n", pos);
      first != std::string_view::npos && (text[first] == '{' || text[first] == '['))
    dpems::detail::fail_input(source, "a CSV table (a header line of column names, then rows)",
                              std::string("a file that starts with '") + text[first] +
                                  "', as JSON does (a vehicle or sweep file?)",
                              "a vehicle file goes to --vehicle; give the table (CSV) here");
}

/// The header's checks: names separated by commas, none empty, none twice (`where`: file:line).
inline void check_csv_header(const std::vector<std::string>& cells, const std::string& where) {
  for (const char sep : {';', '\t'})
    for (std::size_t i = 0; i < cells.size(); ++i)
      if (cells[i].find(sep) != std::string::npos)
        dpems::detail::fail_input(
            where, "column names separated by commas",
            std::string("names separated by ") + (sep == ';' ? "semicolons" : "tabs") + ": '" +
                shown(cells[i]) + "'",
            "save the file as CSV with commas between the columns and '.' as the decimal "
            "point (a spreadsheet in a German or French locale writes ';' and ',')");
  for (std::size_t i = 0; i < cells.size(); ++i)
    if (cells[i].empty())
      dpems::detail::fail_input(where, "a header of column names",
                                "an empty name in column " + std::to_string(i + 1),
                                "the first non-empty line must name every column");
  // a first line of numbers: no header (MATLAB's csvwrite; a trial's "0,0" was told to rename
  // a duplicate column)
  bool numbers = true;
  std::string got;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    char* end = nullptr;
    (void)std::strtod(cells[i].c_str(), &end);
    numbers = numbers && end == cells[i].c_str() + cells[i].size();
    if (i < 6) got += (i ? ", " : "") + shown(cells[i]);
  }
  if (numbers)
    dpems::detail::fail_input(where, "a header line of column names",
                              "a first line of numbers (" + got +
                                  (cells.size() > 6 ? ", ..." : "") +
                                  "): the file has no header line",
                              "add the header line above the data (a cycle: time_s,speed_mps, or "
                              "stage,speed_mps,accel_mps2,gear; docs/vehicle-files.md has every "
                              "table's)");
  for (std::size_t i = 0; i < cells.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (cells[i] == cells[j])
        dpems::detail::fail_input(where, "distinct column names",
                                  "'" + shown(cells[i]) + "' in columns " + std::to_string(j + 1) +
                                      " and " + std::to_string(i + 1),
                                  "rename or remove one of the two columns");
}
/// A data row of `cells` has one value per header column; `last`: the file's last line, without
/// a line end. Throws InvalidInput with the likely cause.
inline void check_row_width(const std::vector<std::string>& cells,
                            const std::vector<std::string>& header, const std::string& where,
                            bool last) {
  if (cells.size() == header.size()) return;
  dpems::detail::fail_input(
      where, std::to_string(header.size()) + " comma-separated values",
      std::to_string(cells.size()),
      // (a trial's trailing commas and comment line were both blamed on decimal commas)
      cells.size() > header.size() && cells.back().empty()
          ? "every row needs one value per header column; this row ends in an empty cell (a "
            "trailing comma, as spreadsheets export): remove the trailing commas"
      : cells.size() > header.size() && !header.empty() && !header[0].empty() && header[0][0] == '#'
          ? "the first line ('" + shown(header[0]) +
                "') is read as the header: remove the comment lines above the header line of "
                "column names"
      : cells.size() > header.size()
          ? "every row needs one value per header column; a decimal comma (13,9) splits a number "
            "in two: use '.' as the decimal point"
      : last ? "every row needs one value per header column; this is the last line and it has no "
               "line end: the file looks cut off (an interrupted copy or download)"
             : "every row needs one value per header column");
}

/// The last line `line` (its `cells`), which has no line end, is not cut off: a file cut off
/// mid-line (an interrupted copy) may end in a number like "12." or "1e", or after a comma
/// ("168,": a trial's got only "use plain decimal numbers").
inline void check_not_cut_off(const std::vector<std::string>& cells, const std::string& line,
                              const std::string& where) {
  const std::string& c = cells.back();
  if (!c.empty() && std::string_view(".eE+-").find(c.back()) == std::string_view::npos) return;
  dpems::detail::fail_input(
      where, "a last line that is complete",
      "'" + shown(line) + "', without a line end and " +
          (c.empty() ? std::string("with its last value missing")
                     : "in a number that ends in '" + std::string(1, c.back()) + "'"),
      std::string("the file looks cut off (an interrupted copy or download): complete ") +
          (!c.empty() && c.back() == '.' ? "the number (" + shown(c) + "0)"
                                         : std::string("the row")) +
          " and end the line, or remove the line");
}

/// The number in cell `c` of the column `column`: finite, plain decimal. Throws InvalidInput.
inline double parse_cell(const std::string& c, const std::string& column,
                         const std::string& where) {
  if (nan_or_inf(c))
    dpems::detail::fail_input(where, "a finite number in column '" + shown(column) + "'",
                              "'" + shown(c) + "'", "replace NaN/inf values");
  if (!plain_decimal(c))
    dpems::detail::fail_input(
        where, "a number in column '" + shown(column) + "'", "'" + shown(c) + "'",
        c.find_first_of(";\t") != std::string::npos
            ? "separate the columns with commas (not semicolons or tabs) "
              "and use '.' as the decimal point"
        : c.empty() ? "fill in the empty cell: every row needs a number in every "
                      "column"
                    : "use plain decimal numbers such as 12.5 or 1e-3");
  errno = 0;
  const double v = std::strtod(c.c_str(), nullptr);
  // ERANGE also flags results below the smallest normal double, which are kept (subnormal or 0);
  // only an overflow to +-HUGE_VAL is out of range
  if (!std::isfinite(v) || (errno == ERANGE && std::abs(v) == HUGE_VAL))
    dpems::detail::fail_input(where, "a finite number in column '" + shown(column) + "'",
                              "'" + shown(c) + "' (beyond the double range, about 1.8e308)",
                              "replace out-of-range values");
  return v;
}
}  // namespace detail

/// Parses CSV text. `source` names it in messages (e.g. the file path).
inline CsvTable parse_csv(std::string_view text, const std::string& source) {
  CsvTable t;
  t.source = source;
  std::size_t pos = 0, lineno = 0;
  bool have_header = false;
  // a UTF-8 byte order mark (as spreadsheet programs write) is not part of the first name
  if (text.substr(0, 3) == "\xEF\xBB\xBF") pos = 3;
  detail::check_csv_text(text, pos, source);
  // lines end in LF or CRLF; a file with CRs only (classic Mac OS) ends its lines in CR
  const char eol = text.find('\n') == std::string_view::npos ? '\r' : '\n';
  while (pos <= text.size()) {
    const std::size_t nl = text.find(eol, pos);
    const std::string_view raw =
        text.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos);
    pos = nl == std::string_view::npos ? text.size() + 1 : nl + 1;
    ++lineno;
    const std::string line = detail::trim(raw);
    if (line.empty()) continue;
    const auto cells = detail::split(line);
    if (!have_header) {
      detail::check_csv_header(cells, source + ":" + std::to_string(lineno));
      t.header = cells;
      have_header = true;
      continue;
    }
    const std::string where = source + ":" + std::to_string(lineno);
    const bool last = nl == std::string_view::npos;
    detail::check_row_width(cells, t.header, where, last);
    if (last) detail::check_not_cut_off(cells, line, where);
    std::vector<double> row(cells.size());
    for (std::size_t i = 0; i < cells.size(); ++i)
      row[i] = detail::parse_cell(cells[i], t.header[i], where);
    t.rows.push_back(std::move(row));
    t.line.push_back(lineno);
  }
  t.text_lines = true;
  if (!have_header)
    dpems::detail::fail_input(source, "a header line and data rows", "an empty file",
                              "check the path and the file's content");
  if (t.rows.empty())
    dpems::detail::fail_input(source, "at least one data row after the header", "none",
                              "the file holds only a header");
  return t;
}

/// What kind of file a `stat` mode is, in the words of dpems' messages: "a regular file", "a
/// folder", "a named pipe (FIFO)", "a character device", "a block device", "a socket", "a symbolic
/// link" (of `lstat`), else "a file of an unknown kind". One classifier for every message that
/// names what stands at a path.
inline const char* file_kind(mode_t mode) noexcept {
  return S_ISREG(mode)    ? "a regular file"
         : S_ISDIR(mode)  ? "a folder"
         : S_ISFIFO(mode) ? "a named pipe (FIFO)"
         : S_ISCHR(mode)  ? "a character device"
         : S_ISBLK(mode)  ? "a block device"
         : S_ISSOCK(mode) ? "a socket"
         : S_ISLNK(mode)  ? "a symbolic link"
                          : "a file of an unknown kind";
}

/// Reads a file's text for `read_csv`: a regular file of at most `max_bytes` bytes. A FIFO, a
/// device (/dev/zero, a terminal), a socket or a directory is rejected without reading or
/// blocking (the file is opened with O_NONBLOCK and its type checked before the first read).
inline std::string read_text_file(const std::string& path, std::size_t max_bytes = csv_max_bytes) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    // the hint by the cause: a trial's unreadable map was told its path is relative
    const int e = errno;
    dpems::detail::fail_input(
        path, "a readable file",
        std::string("one that cannot be opened (") + std::strerror(e) + ")",
        e == EACCES || e == EPERM
            ? "make it and its folders readable (chmod u+r on the file, u+x on the folders), or "
              "ask their owner"
        : e == EMFILE || e == ENFILE ? "too many files are open: raise the limit (ulimit -n)"
        : path.empty() || path[0] == '/'
            ? "check the path"
            : "check the path (it is relative to the working directory)");
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0)
    dpems::detail::fail_input(
        path, "a readable file",
        std::string("one whose type cannot be read (") + std::strerror(errno) + ")",
        "check the path");
  if (!S_ISREG(st.st_mode)) {
    dpems::detail::fail_input(path, "a regular file", file_kind(st.st_mode),
                              "pass the path of the file itself; folders, pipes and devices "
                              "are not read");
  }
  const auto limit_text = [&] {
    return std::to_string(max_bytes) + " bytes (" + std::to_string(max_bytes >> 20) + " MiB)";
  };
  if (static_cast<std::size_t>(st.st_size) > max_bytes)
    dpems::detail::fail_input(path, "a file of at most " + limit_text(),
                              std::to_string(st.st_size) + " bytes",
                              "is this the right file? dpems' map, cycle and vehicle files are "
                              "a few kB to a few MB");
  std::string text;
  text.resize(static_cast<std::size_t>(st.st_size));
  std::size_t have = 0;
  for (;;) {
    if (have == text.size()) {
      if (have > max_bytes)
        dpems::detail::fail_input(path, "a file of at most " + limit_text(),
                                  "a file that grew beyond it while being read", "");
      text.resize(std::min(max_bytes + 1, have + 65536));
    }
    const ssize_t n = ::read(fd, text.data() + have, text.size() - have);
    if (n < 0) {
      if (errno == EINTR) continue;
      dpems::detail::fail_input(path, "a readable file",
                                std::string("a read error (") + std::strerror(errno) + ")", "");
    }
    if (n == 0) break;
    have += static_cast<std::size_t>(n);
  }
  if (have > max_bytes)
    dpems::detail::fail_input(path, "a file of at most " + limit_text(),
                              "a file that grew beyond it while being read", "");
  text.resize(have);
  return text;
}

/// Reads and parses a CSV file (see `read_text_file` for what is read).
inline CsvTable read_csv(const std::string& path, std::size_t max_bytes = csv_max_bytes) {
  return parse_csv(read_text_file(path, max_bytes), path);
}

}  // namespace dpems::hev
