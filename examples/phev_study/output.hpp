#pragma once
// Output folder of phev_study (docs/errors.md, "what phev_study guarantees about your files"):
//  - an advisory lock (flock on the folder itself) so that only one run writes into it; a second
//    run is refused at start, before any solve;
//  - a manifest (.phev_study-manifest) of the files of the current result set, the only files
//    phev_study ever replaces or removes (besides its own staging folders), each with its size
//    and modification time: a result file changed since it was written (a user's edit) is
//    refused like a user's file when it would be replaced, and kept (dropped from the set) when
//    the new set no longer has it;
//  - every file of a new result set is written into a staging folder inside the output folder
//    (.phev_study-staging-XXXXXX, same file system), and the set is swapped in by renames with
//    SIGINT/SIGTERM/SIGHUP blocked: the old set is moved aside, the new one moved in, and on any
//    failure the old one is moved back. A failed or interrupted run removes its staging folder
//    and leaves the earlier set whole; a staging folder left by a killed run (SIGKILL) is
//    recovered and removed by the next run.

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "dpems/hev/csv.hpp"

namespace phev {

/// Thrown for problems with the output folder; main() prints it and exits non-zero.
class OutputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace detail {
inline std::string err(int e) { return std::strerror(e); }

/// Names in a folder (without . and ..), or the errno of opendir.
inline int list(int dirfd, std::vector<std::string>& names) {
  const int fd = ::openat(dirfd, ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return errno;
  DIR* d = ::fdopendir(fd);
  if (!d) {
    const int e = errno;
    ::close(fd);
    return e;
  }
  while (const dirent* e = ::readdir(d)) {
    const std::string n = e->d_name;
    if (n != "." && n != "..") names.push_back(n);
  }
  ::closedir(d);
  return 0;
}

/// Writes all of `content` to the open file `fd`, fsyncs it (where the file system can) and
/// closes it: 0, or the errno of the first failure (the file is closed either way).
inline int write_synced_and_close(int fd, const std::string& content) {
  std::size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int e = n < 0 ? errno : EIO;
      ::close(fd);
      return e;
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 && errno != EINVAL && errno != EROFS) {
    const int e = errno;
    ::close(fd);
    return e;
  }
  return ::close(fd) != 0 ? errno : 0;
}

/// FNV-1a 64 of the regular file `name` in `dirfd` (true), or false when it cannot be read: the
/// manifest's record of a result's content, so that a copy of the folder (cp -r, new times) is
/// not a user's edit.
inline bool file_hash(int dirfd, const std::string& name, std::uint64_t& hash) {
  const int fd = ::openat(dirfd, name.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK);
  if (fd < 0) return false;
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return false;
  }
  std::uint64_t h = 0xcbf29ce484222325ULL;
  char buf[65536];
  ssize_t n;
  while ((n = ::read(fd, buf, sizeof buf)) > 0 || (n < 0 && errno == EINTR))
    for (ssize_t i = 0; i < n; ++i) h = (h ^ static_cast<unsigned char>(buf[i])) * 0x100000001b3ULL;
  ::close(fd);
  if (n < 0) return false;
  hash = h;
  return true;
}

/// renameat without replacing an existing target (renameat2 RENAME_NOREPLACE where the file
/// system has it; otherwise a check, then renameat).
inline int rename_noreplace(int from_dir, const std::string& from, int to_dir,
                            const std::string& to) {
#ifdef RENAME_NOREPLACE
  if (::renameat2(from_dir, from.c_str(), to_dir, to.c_str(), RENAME_NOREPLACE) == 0) return 0;
  if (errno != EINVAL && errno != ENOSYS) return errno;
#endif
  struct stat st {};
  if (::fstatat(to_dir, to.c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0) return EEXIST;
  return ::renameat(from_dir, from.c_str(), to_dir, to.c_str()) == 0 ? 0 : errno;
}

/// Blocks SIGINT, SIGTERM and SIGHUP for its lifetime (a signal then waits until the end).
class BlockSignals {
 public:
  BlockSignals() {
    sigset_t s;
    sigemptyset(&s);
    sigaddset(&s, SIGINT);
    sigaddset(&s, SIGTERM);
    sigaddset(&s, SIGHUP);
    sigprocmask(SIG_BLOCK, &s, &old_);
  }
  ~BlockSignals() { sigprocmask(SIG_SETMASK, &old_, nullptr); }
  BlockSignals(const BlockSignals&) = delete;
  BlockSignals& operator=(const BlockSignals&) = delete;

 private:
  sigset_t old_{};
};
}  // namespace detail

/// A file of a manifest as written: size, modification time (ns) and, from session 20, the
/// content's hash. size -1: a manifest of before session 10 (the name alone).
struct ManifestEntry {
  long long size = -1, mtime_ns = -1;
  bool has_hash = false;
  std::uint64_t hash = 0;
  /// The modification time of `st` in ns, as a manifest records it.
  static long long mtime_of(const struct stat& st) {
    return static_cast<long long>(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec;
  }
  /// A record, and `st` has its size and time (what a run's own files in a staging folder's
  /// manifest are known by: renames keep both).
  bool same_stamp(const struct stat& st) const {
    return size >= 0 && st.st_size == size && mtime_of(st) == mtime_ns;
  }
  /// The file `name` in `dirfd` (whose stat is `st`) is as written: the same size and time, or
  /// the same size and content (a copy of the folder has new times).
  bool unchanged(int dirfd, const std::string& name, const struct stat& st) const {
    if (size < 0) return true;  // no record
    if (st.st_size != size) return false;
    if (mtime_of(st) == mtime_ns) return true;
    std::uint64_t h = 0;
    return has_hash && detail::file_hash(dirfd, name, h) && h == hash;
  }
};

/// Parses one manifest line's record after the name ("\tsize\tmtime_ns[\thash]").
inline ManifestEntry parse_manifest_record(const char* rest) {
  ManifestEntry e;
  unsigned long long h = 0;
  const int got = std::sscanf(rest, "\t%lld\t%lld\t%llx", &e.size, &e.mtime_ns, &h);
  if (got < 2) return ManifestEntry{};
  e.has_hash = got == 3;
  e.hash = h;
  return e;
}

/// The lines of a manifest's text in order, each as its name and record: one line per file,
/// "name<TAB>size<TAB>mtime_ns[<TAB>hash]", or the name alone (a manifest of before session 10).
inline std::vector<std::pair<std::string, ManifestEntry>> parse_manifest(const std::string& text) {
  std::vector<std::pair<std::string, ManifestEntry>> lines;
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t end = std::min(text.find('\n', at), text.size());
    const std::string line = text.substr(at, end - at);
    at = end + 1;
    const std::size_t tab = line.find('\t');
    lines.emplace_back(line.substr(0, tab), tab == std::string::npos
                                                ? ManifestEntry{}
                                                : parse_manifest_record(line.c_str() + tab));
  }
  return lines;
}

/// The files the manifest of the result set in `dir` lists (none without one), each as
/// written: a study run and a sweep's merge check that the folder does not hold the other's
/// results, and the merge that it would not replace a result the user changed.
inline std::map<std::string, ManifestEntry> manifest_stamps(const std::filesystem::path& dir) {
  std::error_code ec;
  const auto p = dir / ".phev_study-manifest";
  std::map<std::string, ManifestEntry> files;
  if (!std::filesystem::is_regular_file(p, ec) || std::filesystem::file_size(p, ec) > (1U << 20))
    return files;
  std::FILE* f = std::fopen(p.c_str(), "rb");
  if (!f) return files;
  std::string text(1U << 20, '\0');
  text.resize(std::fread(text.data(), 1, text.size(), f));
  std::fclose(f);
  for (auto& [name, entry] : parse_manifest(text)) files[name] = entry;
  return files;
}

/// The names manifest_stamps lists.
inline std::set<std::string> manifest_names(const std::filesystem::path& dir) {
  std::set<std::string> names;
  for (const auto& [n, stamp] : manifest_stamps(dir)) names.insert(n);
  return names;
}

/// The prefix of a refusal (see `refusal`) for a kind of file a result set never replaces (a
/// folder, a pipe, a device or a socket), before the kind's name.
inline constexpr const char* never_replaced = "never:";

/// Why a new result set may not replace the file `name` in the folder `dirfd` (`st`: its
/// `lstat`), or "" when it may: `never:` and its kind for a folder, named pipe, socket or device
/// (not even with `force`); else, unless `force`, "not-created" where the previous result set
/// does not list it (`written` null), "changed" where it is not as `written` records, and
/// "read-only" where its write permission was taken away since. A study run's OutputDir and a
/// sweep's merge.
inline std::string refusal(int dirfd, const std::string& name, const struct stat& st,
                           const ManifestEntry* written, bool force) {
  // someone's plumbing, not a result (a FIFO was "a file it did not create", or "changed
  // since" where a result had been)
  if (!S_ISREG(st.st_mode) && !S_ISLNK(st.st_mode))
    return std::string(never_replaced) + dpems::hev::file_kind(st.st_mode);
  if (force) return "";
  if (!written) return "not-created";
  if (!written->unchanged(dirfd, name, st)) return "changed";
  if (S_ISREG(st.st_mode) && (st.st_mode & (S_IWUSR | S_IWGRP | S_IWOTH)) == 0) return "read-only";
  return "";
}

/// The message for `refusal`'s reason `why` about the file at `path`: `force_option` (the program
/// has --force: the hints offer it), `by` (what would replace the file: "phev_study", or "--merge"
/// for a sweep's merge).
inline std::string refusal_message(const std::string& path, const std::string& why,
                                   bool force_option, const std::string& by) {
  const std::string pre = (by == "phev_study" ? "phev_study: " : "phev_study sweep: ") + path;
  const std::string force = force_option ? "pass --force to overwrite it, " : "";
  const std::string which = by == "phev_study" ? "" : ", which " + by + " would replace";
  if (why.rfind(never_replaced, 0) == 0)
    return pre + ": expected a file that " + by + " can replace, got " +
           why.substr(std::strlen(never_replaced)) + ", which it never replaces" +
           (force_option ? ", not even with --force" : "") +
           ". Hint: move it away, or choose another --out";
  if (why == "changed")
    return pre +
           ": expected a result file as an earlier run wrote it, got one changed since (its size "
           "or content differ)" +
           which + ". Hint: move it away to keep your changes, " + force +
           "or choose another --out";
  if (why == "read-only")
    return pre + ": expected a result file that " + by +
           " may replace, got one made read-only since an "
           "earlier run wrote it. Hint: move it away to keep it, " +
           (force_option ? "pass --force to replace it, " : "") + "or choose another --out";
  return pre +
         ": expected a file that phev_study created in an earlier run, got a file it did not "
         "create" +
         which + ". Hint: " + (force_option ? force + "or " : "move it away, or ") +
         "choose another --out";
}

class OutputDir {
 public:
  static constexpr const char* manifest_name = ".phev_study-manifest";
  static constexpr const char* staging_prefix = ".phev_study-staging-";
  /// The file that marks a staging folder as this program's (recovery touches no other).
  static constexpr const char* staging_marker = ".phev_study-staging";

  /// Creates the folder if needed, locks it, reads the manifest, recovers staging folders of
  /// killed runs and creates this run's staging folder. Throws OutputError.
  /// `force_option`: the program has --force (the hints offer it).
  OutputDir(std::filesystem::path dir, bool force, bool force_option = true)
      : dir_(std::move(dir)), force_(force), force_option_(force_option) {
    using detail::err;
    std::error_code ec;
    // the folders this run creates, deepest first: removed again when it ends without results
    for (auto p = dir_; !p.empty() && !std::filesystem::exists(std::filesystem::symlink_status(p));
         p = p.parent_path()) {
      created_.push_back(p);
      if (p == p.parent_path() || p.filename().empty()) break;
    }
    std::filesystem::create_directories(dir_, ec);
    dirfd_ = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dirfd_ < 0) {
      const int e = errno;
      throw OutputError("phev_study: output folder " + dir_.string() +
                        ": expected a folder that can be created, got " +
                        what_is_there(dir_, e, ec) + ". Hint: choose another --out");
    }
    if (::flock(dirfd_, LOCK_EX | LOCK_NB) != 0) {
      const int e = errno;
      ::close(dirfd_);
      dirfd_ = -1;
      if (e == EWOULDBLOCK)
        throw OutputError("phev_study: output folder " + dir_.string() +
                          ": expected a folder no other run is writing to, got one in use by "
                          "another phev_study run or sweep (it holds the folder's lock). Hint: "
                          "wait for that run to finish, or choose another --out");
      throw OutputError("phev_study: output folder " + dir_.string() +
                        ": expected a folder that can be locked, got: " + err(e) +
                        ". Hint: choose another --out (on a local file system)");
    }
    try {
      read_manifest();
      recover_stale_staging();
      make_staging();
    } catch (...) {
      close_dir();
      throw;
    }
  }
  ~OutputDir() {
    if (stagefd_ >= 0) discard_staging();
    close_dir();
    // a run that created --out and ends without results (a bad cycle, an interrupt) leaves no
    // empty folder behind (a trial's did, for a bad cycle but not for a bad vehicle); only
    // empty folders go (rmdir), and only those this run created
    if (!committed_)
      for (const auto& p : created_)
        if (::rmdir(p.c_str()) != 0) break;
  }
  OutputDir(const OutputDir&) = delete;
  OutputDir& operator=(const OutputDir&) = delete;

  const std::filesystem::path& path() const { return dir_; }
  /// This run's staging folder (child programs run in it).
  std::filesystem::path staging() const { return dir_ / staging_name_; }
  /// The staging folder's descriptor (for a child's working folder: its path can be over
  /// PATH_MAX, or gone when the user renamed --out during the run).
  int staging_fd() const { return stagefd_; }
  /// True when `dir` holds a folder named as this program's staging folders are.
  static bool has_staging(const std::filesystem::path& dir) {
    std::error_code ec;
    for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
      if (is_staging_name(it->path().filename().string())) return true;
    return false;
  }

  /// After a commit: why the staging folder could not be removed (e.g. "Too many open files"),
  /// or "" when it was; the next run into the folder removes it (the callers say so).
  std::string staging_left() const {
    return staging_left_.empty() ? ""
                                 : "phev_study: warning: could not remove " + staging().string() +
                                       " (" + staging_left_ +
                                       "); the results are complete, and the next run into the "
                                       "folder removes it";
  }
  /// Names of the previous result set (from the manifest).
  const std::set<std::string>& previous_set() const { return owned_; }
  /// Files of the previous set that changed or were made read-only since they were written and
  /// that the new set does not have: the last commit kept them in place, outside the result set.
  const std::vector<std::string>& kept_changed() const { return kept_changed_; }

  /// Files of the previous set that the new set does not have and that are inputs of this run
  /// (protect): kept in place, outside the result set.
  const std::vector<std::string>& kept_inputs() const { return kept_inputs_; }

  /// Marks files this run reads (the vehicle file, its maps, the cycle): none of them is ever
  /// replaced or moved aside, not even with --force, whatever name it has in the folder (a
  /// hard link included). Paths that do not exist are skipped. Claims `planned` again.
  void protect(const std::vector<std::string>& inputs, const std::vector<std::string>& planned) {
    for (const auto& p : inputs) {
      struct stat st {};
      if (!p.empty() && ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode))
        inputs_.emplace(std::make_pair(st.st_dev, st.st_ino), p);
    }
    for (const auto& f : planned) claim(f);
  }

  /// True when `name` may be (over)written: it does not exist, or this program created it, or
  /// --force; never when it is a folder, a named pipe, socket or device, or one of the run's
  /// inputs (protect).
  bool can_replace(const std::string& name, std::string* why = nullptr) const {
    struct stat st {};
    if (::fstatat(dirfd_, name.c_str(), &st, AT_SYMLINK_NOFOLLOW) != 0) return true;
    std::string r;
    if (const std::string in = input_at(name); !in.empty()) {
      r = "input:" + in;
    } else {
      const ManifestEntry none;
      const auto it = stamps_.find(name);
      const ManifestEntry* written =
          it != stamps_.end() ? &it->second : (owned_.count(name) ? &none : nullptr);
      r = refusal(dirfd_, name, st, written, force_);
    }
    if (why) *why = r;
    return r.empty();
  }

  /// Checks, before any solve, that `name` may be (over)written; throws OutputError if not.
  void claim(const std::string& name) const {
    std::string why;
    if (can_replace(name, &why)) return;
    const std::string p = (dir_ / name).string();
    if (why.rfind("input:", 0) == 0)
      throw OutputError("phev_study: " + p +
                        ": expected a file that phev_study may replace, got one of this run's "
                        "inputs (" +
                        why.substr(6) +
                        "), which a result of that name would overwrite (--force does not "
                        "change that). Hint: choose another --out, or keep the input elsewhere");
    throw OutputError(refusal_message(p, why, force_option_, "phev_study"));
  }

  /// Writes `content` to `name` in the staging folder and adds it to the new result set.
  void write(const std::string& name, const std::string& content) {
    claim(name);
    write_staged(name, content);
    set_.insert(name);
  }

  /// Adds a file a child program wrote into the staging folder (renamed from `tmp` there).
  void adopt_staged(const std::string& tmp, const std::string& name) {
    claim(name);
    if (tmp != name && ::renameat(stagefd_, tmp.c_str(), stagefd_, name.c_str()) != 0)
      throw OutputError("phev_study: cannot rename " + (staging() / tmp).string() + " to " + name +
                        ": " + detail::err(errno));
    set_.insert(name);
  }
  /// True when the staging folder holds `name` (a regular file), and with `nonempty`, one of at
  /// least a byte.
  bool staged(const std::string& name, bool nonempty = false) const {
    struct stat st {};
    return ::fstatat(stagefd_, name.c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0 &&
           S_ISREG(st.st_mode) && (!nonempty || st.st_size > 0);
  }
  /// Removes a staged file that is not part of the result set.
  void unstage(const std::string& name) { ::unlinkat(stagefd_, name.c_str(), 0); }

  /// Swaps the new result set in for the previous one, with SIGINT/SIGTERM/SIGHUP blocked.
  /// `cancelled` is checked once more with the signals blocked: if set, nothing is swapped and
  /// false is returned; then `blocked("swap")` is called (a test hook), and
  /// `blocked("swap-aside-N")` / `blocked("swap-in-N")` after the N-th file moved aside / in (a
  /// kill there is an unfinished swap, undone by the next run) and `blocked("swap-done")` once
  /// the manifest is in place. Throws OutputError (the
  /// previous set restored) when a rename fails.
  template <class Cancelled, class Blocked>
  bool commit(const Cancelled& cancelled, const Blocked& blocked) {
    using detail::err;
    write_staged(manifest_name, manifest_text());
    const detail::BlockSignals block;
    if (cancelled()) return false;
    blocked(std::string("swap"));
    if (::mkdirat(stagefd_, ".old", 0700) != 0) {
      const int e = errno;
      if (e == ENOENT && folder_deleted()) throw OutputError(deleted_message(dir_.string()));
      throw OutputError("phev_study: cannot create " + (staging() / ".old").string() + ": " +
                        err(e) + ". Hint: check free space; " + earlier_results());
    }
    // files to move aside: the previous set, and files --force lets this set overwrite
    std::vector<std::string> aside;
    kept_changed_.clear();
    kept_inputs_.clear();
    for (const auto& n : owned_) {
      // an earlier result that this run reads: kept where it is, outside the set
      if (!set_.count(n) && !input_at(n).empty()) {
        kept_inputs_.push_back(n);
        continue;
      }
      // a result the new set drops but the user changed, made read-only or replaced with a
      // folder or pipe: kept where it is, outside the set
      if (!set_.count(n) && !can_replace(n)) {
        kept_changed_.push_back(n);
        continue;
      }
      aside.push_back(n);
    }
    for (const auto& n : set_)
      if (!owned_.count(n)) aside.push_back(n);
    std::vector<std::string> moved_aside, moved_in;
    auto fail = [&](const std::string& what, int e) {
      for (auto it = moved_in.rbegin(); it != moved_in.rend(); ++it)
        ::renameat(dirfd_, it->c_str(), stagefd_, it->c_str());
      bool restored = true;
      for (auto it = moved_aside.rbegin(); it != moved_aside.rend(); ++it)
        restored =
            ::renameat(stagefd_, (".old/" + *it).c_str(), dirfd_, it->c_str()) == 0 && restored;
      keep_old_ = !restored;
      if (e == ENOENT && folder_deleted()) throw OutputError(deleted_message(dir_.string()));
      // (a trial's rm -rf of the output folder, running beside the swap, removed staged files
      // first: "No such file or directory. Hint: the earlier results ... are unchanged")
      const std::string removed =
          e == ENOENT ? "a file of this run was removed while it ran (an rm of the output folder "
                        "or its staging folder?): run again with an --out that is kept until "
                        "the run ends; "
                      : "";
      throw OutputError("phev_study: " + what + ": " + err(e) + ". Hint: " + removed +
                        (restored
                             ? earlier_results()
                             : "the earlier results are kept in " + (staging() / ".old").string()));
    };
    for (const auto& n : aside) {
      struct stat st {};
      if (::fstatat(dirfd_, n.c_str(), &st, AT_SYMLINK_NOFOLLOW) != 0) continue;  // gone
      if (S_ISDIR(st.st_mode)) {
        if (set_.count(n))
          fail("cannot replace " + (dir_ / n).string() + " (a folder appeared there)", EISDIR);
        continue;  // never remove a folder
      }
      if (::renameat(dirfd_, n.c_str(), stagefd_, (".old/" + n).c_str()) != 0)
        fail("cannot move " + (dir_ / n).string() + " aside", errno);
      moved_aside.push_back(n);
      blocked("swap-aside-" + std::to_string(moved_aside.size()));
    }
    for (const auto& n : set_) {
      const int e = detail::rename_noreplace(stagefd_, n, dirfd_, n);
      if (e) fail("cannot move " + n + " into " + dir_.string(), e);
      moved_in.push_back(n);
      blocked("swap-in-" + std::to_string(moved_in.size()));
    }
    // the manifest last: until here the previous manifest describes the folder
    if (::renameat(stagefd_, manifest_name, dirfd_, manifest_name) != 0)
      fail("cannot replace " + (dir_ / manifest_name).string(), errno);
    blocked(std::string("swap-done"));
    owned_ = set_;
    committed_ = true;
    discard_staging();
    return true;
  }

  /// What stands at the output path `dir` when it cannot be opened as a folder (open's error
  /// `e`, create_directories' `ec`): "a regular file", "a symbolic link to X, which does not
  /// exist", ..., else the error. A study run's folder and a sweep's.
  static std::string what_is_there(const std::filesystem::path& dir, int e,
                                   const std::error_code& ec) {
    struct stat st {};
    if (::lstat(dir.c_str(), &st) != 0 && errno == ENOTDIR) {
      // a folder of the path is not one: name it (afile/sub, where afile is a file)
      for (auto p = dir.parent_path(); !p.empty() && p != p.parent_path(); p = p.parent_path())
        if (::stat(p.c_str(), &st) == 0 && !S_ISDIR(st.st_mode))
          return "a path through " + p.string() + ", which is not a folder (a file)";
    }
    if (::lstat(dir.c_str(), &st) == 0) {
      if (S_ISLNK(st.st_mode)) {
        std::error_code rc;
        const auto target = std::filesystem::read_symlink(dir, rc);
        const std::string link = "a symbolic link to " + (rc ? std::string("?") : target.string());
        struct stat ts {};
        if (::stat(dir.c_str(), &ts) != 0)
          return errno == ELOOP
                     ? link +
                           ", one of a loop of links that never reaches a folder (remove "
                           "one of them)"
                     : link + ", which does not exist (create that folder, or remove the link)";
        if (!S_ISDIR(ts.st_mode)) return link + ", which is not a folder";
      } else if (S_ISREG(st.st_mode)) {
        return "a regular file of " + std::to_string(static_cast<long long>(st.st_size)) +
               " bytes (not a folder)";
      } else if (!S_ISDIR(st.st_mode)) {
        return std::string(dpems::hev::file_kind(st.st_mode)) + ", not a folder";
      }
    }
    // a relative path in a working folder that was deleted (the shell still "in" it)
    if (dir.is_relative()) {
      std::vector<char> cwd(PATH_MAX + 1);
      if (::getcwd(cwd.data(), cwd.size()) == nullptr && errno == ENOENT)
        return "a path relative to the working folder, which no longer exists (it was deleted "
               "or moved while this shell was in it: cd to an existing folder, or give an "
               "absolute --out)";
    }
    return std::string("the error: ") + (ec ? ec.message() : detail::err(e));
  }

 private:
  /// What a failed write or swap leaves behind, for its message.
  std::string earlier_results() const {
    return owned_.empty() ? std::string("this run wrote no results")
                          : "the earlier results in " + dir_.string() + " are unchanged";
  }
  /// True when the output folder, or this run's staging folder in it, was deleted since the run
  /// opened them (its link count is 0: a write there fails with "No such file or directory").
  bool folder_deleted() const {
    struct stat st {};
    return (::fstat(dirfd_, &st) == 0 && st.st_nlink == 0) ||
           (stagefd_ >= 0 && ::fstat(stagefd_, &st) == 0 && st.st_nlink == 0);
  }
  /// The message for a write at `shown` that failed because folder_deleted() (a trial's said
  /// "expected a writable output folder with free space ... Hint: free space").
  std::string deleted_message(const std::string& shown) const {
    return "phev_study: cannot write " + shown + ": expected the output folder " + dir_.string() +
           " to stay in place while the run writes its results, got it deleted during the run "
           "(rm of the folder or of a folder above it). Hint: run again with an --out that is "
           "kept until the run ends; this run wrote no results";
  }

  void close_dir() {
    if (dirfd_ >= 0) ::close(dirfd_);  // releases the lock
    dirfd_ = -1;
  }

  /// One line per file of the new set: name, size and modification time (of the staged file:
  /// renames keep both), tab-separated.
  std::string manifest_text() const {
    std::string m;
    for (const auto& n : set_) {
      struct stat st {};
      m += n;
      if (::fstatat(stagefd_, n.c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0) {
        m += "\t" + std::to_string(st.st_size) + "\t" + std::to_string(ManifestEntry::mtime_of(st));
        std::uint64_t h = 0;
        if (detail::file_hash(stagefd_, n, h)) {
          char hex[20];
          std::snprintf(hex, sizeof hex, "\t%016llx", static_cast<unsigned long long>(h));
          m += hex;
        }
      }
      m += "\n";
    }
    return m;
  }

  void read_manifest() {
    using detail::err;
    const std::string p = (dir_ / manifest_name).string();
    struct stat st {};
    if (::fstatat(dirfd_, manifest_name, &st, AT_SYMLINK_NOFOLLOW) != 0) {
      if (errno == ENOENT) return;  // a new folder
      throw OutputError("phev_study: " + p + ": expected a readable manifest, got: " + err(errno) +
                        ". Hint: check the folder's permissions, or choose another --out");
    }
    if (!S_ISREG(st.st_mode))
      throw OutputError(
          "phev_study: " + p + ": expected the manifest of phev_study (a regular file), got " +
          dpems::hev::file_kind(st.st_mode) + ". Hint: move it away, or choose another --out");
    if (st.st_size > (1 << 20))
      throw OutputError("phev_study: " + p + ": expected a manifest of at most 1 MiB, got " +
                        std::to_string(st.st_size) +
                        " bytes. Hint: move it away, or choose another --out");
    const int fd = ::openat(dirfd_, manifest_name, O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0)
      throw OutputError(
          "phev_study: " + p +
          ": expected a readable manifest of the files phev_study created, got: " + err(errno) +
          ". Hint: make it readable (chmod u+r), or choose another --out");
    std::string text(static_cast<std::size_t>(st.st_size), '\0');
    std::size_t have = 0;
    while (have < text.size()) {
      const ssize_t n = ::read(fd, text.data() + have, text.size() - have);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        const int e = n < 0 ? errno : EIO;
        ::close(fd);
        throw OutputError("phev_study: " + p + ": expected a readable manifest, got: " + err(e) +
                          ". Hint: choose another --out");
      }
      have += static_cast<std::size_t>(n);
    }
    ::close(fd);
    for (const auto& [line, entry] : parse_manifest(text)) {
      // only plain names: the manifest never makes phev_study touch anything outside the folder
      if (!line.empty() && line.find('/') == std::string::npos && line != "." && line != ".." &&
          line != manifest_name && line.rfind(staging_prefix, 0) != 0) {
        owned_.insert(line);
        if (entry.size >= 0) stamps_[line] = entry;
      }
    }
  }

  /// Staging folders of runs that were killed (we hold the lock, so none is in use). Only folders
  /// this program made are touched: a name from make_temp_folder holding the staging marker, and
  /// only regular files in them (a trial's own folder .phev_study-staging-mine was removed with its
  /// thesis.tex). A swap the kill left unfinished (the new manifest still staged) is undone: the
  /// files the killed run moved in (by name, size and time as its manifest has them) go back,
  /// then the earlier set comes back from .old (a trial's recovery mixed the new study_A.csv
  /// with the old summary.json, deleted the old study_A.csv and then called it changed since).
  /// A finished swap (the manifest moved in) leaves .old to delete.
  void recover_stale_staging() {
    using detail::err;
    std::vector<std::string> names;
    if (detail::list(dirfd_, names) != 0) return;
    for (const auto& n : names) {
      if (!is_staging_name(n)) continue;
      const int fd = ::openat(dirfd_, n.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC | O_NOFOLLOW);
      if (fd < 0) continue;
      struct stat st {};
      if (::fstatat(fd, staging_marker, &st, AT_SYMLINK_NOFOLLOW) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        ::unlinkat(dirfd_, n.c_str(), AT_REMOVEDIR);  // only when empty
        continue;
      }
      const bool unfinished = ::fstatat(fd, manifest_name, &st, AT_SYMLINK_NOFOLLOW) == 0;
      const int old = ::openat(fd, ".old", O_RDONLY | O_DIRECTORY | O_CLOEXEC | O_NOFOLLOW);
      if (old >= 0 && unfinished) {
        for (const auto& [f, stamp] : staged_manifest(fd)) {
          struct stat in {};
          if (::fstatat(fd, f.c_str(), &in, AT_SYMLINK_NOFOLLOW) == 0) continue;  // not moved in
          if (::fstatat(dirfd_, f.c_str(), &in, AT_SYMLINK_NOFOLLOW) == 0 && S_ISREG(in.st_mode) &&
              stamp.same_stamp(in))
            ::renameat(dirfd_, f.c_str(), fd, f.c_str());
        }
        std::vector<std::string> kept;
        detail::list(old, kept);
        for (const auto& k : kept) {
          if (const int e = detail::rename_noreplace(old, k, dirfd_, k)) {
            ::close(old);
            ::close(fd);
            throw OutputError(
                "phev_study: " + (dir_ / n / ".old" / k).string() +
                ": expected to put this earlier result back (a run killed while it swapped "
                "result sets had moved it aside), got " +
                (e == EEXIST ? std::string("another file in its place, ") + (dir_ / k).string()
                             : err(e)) +
                ". Hint: move one of the two away and run again; nothing was removed");
          }
        }
      } else if (old >= 0) {
        std::vector<std::string> replaced;  // the previous set, replaced by a finished swap
        detail::list(old, replaced);
        for (const auto& k : replaced) ::unlinkat(old, k.c_str(), 0);
      }
      if (old >= 0) {
        ::close(old);
        ::unlinkat(fd, ".old", AT_REMOVEDIR);
      }
      std::vector<std::string> files;
      detail::list(fd, files);
      for (const auto& f : files)
        if (::fstatat(fd, f.c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0 && !S_ISDIR(st.st_mode))
          ::unlinkat(fd, f.c_str(), 0);
      ::close(fd);
      ::unlinkat(dirfd_, n.c_str(), AT_REMOVEDIR);
    }
  }

  /// A name make_temp_folder gives a staging folder: the prefix and six letters or digits.
  static bool is_staging_name(const std::string& n) {
    const std::size_t p = std::char_traits<char>::length(staging_prefix);
    if (n.size() != p + 6 || n.compare(0, p, staging_prefix) != 0) return false;
    for (std::size_t i = p; i < n.size(); ++i)
      if (!std::isalnum(static_cast<unsigned char>(n[i]))) return false;
    return true;
  }

  /// The names and stamps of a staging folder's manifest (a killed run's new set).
  static std::map<std::string, ManifestEntry> staged_manifest(int stagefd) {
    std::map<std::string, ManifestEntry> files;
    const int fd = ::openat(stagefd, manifest_name, O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    if (fd < 0) return files;
    std::string text;
    char buf[4096];
    for (ssize_t got; (got = ::read(fd, buf, sizeof buf)) > 0 && text.size() < (1U << 20);)
      text.append(buf, static_cast<std::size_t>(got));
    ::close(fd);
    for (const auto& [name, entry] : parse_manifest(text))
      // a line without a record is never matched (same_stamp), so its file is never moved
      if (entry.size >= 0 && !name.empty() && name.find('/') == std::string::npos && name != "." &&
          name != "..")
        files[name] = entry;
    return files;
  }

  /// mkdtemp in the folder `dirfd` (the prefix and six letters or digits, mode 0700): `name`
  /// takes the folder's name; returns 0 or the error. Relative to the folder's descriptor, as
  /// every other file operation here: a trial's --out of 4076 characters was created, but
  /// mkdtemp of the whole path was over PATH_MAX, and the run stopped with "check permissions
  /// and free space".
  static int make_temp_folder(int dirfd, std::string& name) {
    static constexpr char alnum[] =
        "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789";
    std::uint64_t x =
        static_cast<std::uint64_t>(::getpid()) * 0x9E3779B97F4A7C15ULL ^
        static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
    for (int attempt = 0; attempt < 1000; ++attempt) {
      name = staging_prefix;
      for (int i = 0; i < 6; ++i) {
        x = x * 6364136223846793005ULL + 1442695040888963407ULL;  // (an LCG: names, not secrets)
        name += alnum[(x >> 33) % (sizeof alnum - 1)];
      }
      if (::mkdirat(dirfd, name.c_str(), 0700) == 0) return 0;
      if (errno != EEXIST) return errno;
    }
    return EEXIST;
  }

  void make_staging() {
    using detail::err;
    if (const int e = make_temp_folder(dirfd_, staging_name_))
      throw OutputError("phev_study: output folder " + dir_.string() +
                        ": expected a writable folder, got: " + err(e) +
                        (e == ENOSPC || e == EDQUOT
                             ? ". Hint: free some space, or choose another --out"
                             : ". Hint: check the folder's permissions (chmod u+w), or choose "
                               "another --out"));
    stagefd_ = ::openat(dirfd_, staging_name_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (stagefd_ < 0) {
      const int e = errno;
      ::unlinkat(dirfd_, staging_name_.c_str(), AT_REMOVEDIR);
      throw OutputError("phev_study: cannot open " + staging().string() + ": " + err(e));
    }
    try {
      write_staged(staging_marker, "a staging folder of phev_study: the next run removes it\n");
    } catch (...) {  // (a full disk): no staging folder is left behind
      ::close(stagefd_);
      stagefd_ = -1;
      ::unlinkat(dirfd_, staging_name_.c_str(), AT_REMOVEDIR);
      throw;
    }
  }

  /// Removes the staging folder and what it holds (files moved aside during a failed commit are
  /// kept when they could not be restored).
  void discard_staging() {
    if (!keep_old_) {
      const int old = ::openat(stagefd_, ".old", O_RDONLY | O_DIRECTORY | O_CLOEXEC | O_NOFOLLOW);
      if (old >= 0) {
        std::vector<std::string> files;
        detail::list(old, files);
        for (const auto& f : files) ::unlinkat(old, f.c_str(), 0);
        ::close(old);
        ::unlinkat(stagefd_, ".old", AT_REMOVEDIR);
      }
    }
    std::vector<std::string> files;
    detail::list(stagefd_, files);
    for (const auto& f : files)
      if (f != ".old" && f != staging_marker) ::unlinkat(stagefd_, f.c_str(), 0);
    // the marker last, and only with .old gone: a folder left behind (files kept, or an
    // open-file limit that stopped the listing) stays one the next run recovers
    struct stat st {};
    if (::fstatat(stagefd_, ".old", &st, AT_SYMLINK_NOFOLLOW) != 0)
      ::unlinkat(stagefd_, staging_marker, 0);
    ::close(stagefd_);
    stagefd_ = -1;
    if (::unlinkat(dirfd_, staging_name_.c_str(), AT_REMOVEDIR) != 0 && errno != ENOENT)
      staging_left_ = detail::err(errno);
  }

  void write_staged(const std::string& name, const std::string& content) {
    using detail::err;
    const std::string shown = (dir_ / name).string();
    auto fail = [&](int e) {
      ::unlinkat(stagefd_, name.c_str(), 0);
      // e was taken before the cleanup call, which may change errno
      if (e == ENOENT && folder_deleted()) throw OutputError(deleted_message(shown));
      throw OutputError("phev_study: cannot write " + shown +
                        ": expected a writable output folder with free space, got: " + err(e) +
                        ". Hint: " +
                        (e == EFBIG                   ? "raise the file-size limit (ulimit -f)"
                         : e == EMFILE || e == ENFILE ? "raise the open-file limit (ulimit -n)"
                                                      : "free space") +
                        " or choose another --out; " + earlier_results());
    };
    const int fd = ::openat(stagefd_, name.c_str(),
                            O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0) fail(errno);
    if (const int e = detail::write_synced_and_close(fd, content)) fail(e);
  }

  std::filesystem::path dir_;
  bool force_;
  bool force_option_;
  int dirfd_ = -1, stagefd_ = -1;
  std::string staging_name_;
  bool keep_old_ = false;
  std::string staging_left_;                     ///< see staging_left()
  std::vector<std::filesystem::path> created_;   ///< folders the constructor made, deepest first
  bool committed_ = false;                       ///< a result set was committed
  std::set<std::string> owned_;                  ///< the previous result set (the manifest)
  std::map<std::string, ManifestEntry> stamps_;  ///< their sizes, times and hashes as written
  std::vector<std::string> kept_changed_;        ///< see kept_changed()
  std::vector<std::string> kept_inputs_;         ///< see kept_inputs()
  std::set<std::string> set_;                    ///< the new result set, in the staging folder
  /// This run's input files by (device, inode), with the path they were given as.
  std::map<std::pair<dev_t, ino_t>, std::string> inputs_;

  /// The input `name` in the folder is (the same file, even through a hard link), or "".
  std::string input_at(const std::string& name) const {
    struct stat st {};
    if (inputs_.empty() || ::fstatat(dirfd_, name.c_str(), &st, AT_SYMLINK_NOFOLLOW) != 0 ||
        !S_ISREG(st.st_mode))
      return "";
    const auto it = inputs_.find({st.st_dev, st.st_ino});
    return it == inputs_.end() ? "" : it->second;
  }
};

/// Number for CSV: shortest form that round-trips to 1e-9 relative; NaN becomes `nan_as`.
inline std::string fmt(double v, const char* nan_as = "") {
  if (!std::isfinite(v)) return nan_as;
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

}  // namespace phev
