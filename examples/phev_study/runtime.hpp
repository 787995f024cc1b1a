#pragma once
// Process-level machinery of phev_study shared by a study run and a sweep (docs/errors.md):
// SIGINT/SIGTERM/SIGHUP handling (a flag the solves poll through Options::cancel, the first
// signal kept for the exit status 128 + signal), the phase names of the test hook
// PHEV_STUDY_TEST_SIGNAL, and gnuplot as a child process with an argument vector (never a
// shell) that writes into the staging folder of an OutputDir.

#include <fcntl.h>
#include <spawn.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "output.hpp"

extern char** environ;

namespace phev {

// ---- signals -----------------------------------------------------------------------------------
inline std::atomic<bool> g_cancel{false};        // Options::cancel of the backward passes
inline volatile std::sig_atomic_t g_signal = 0;  // the first signal received
extern "C" inline void phev_on_signal(int sig) {
  if (g_signal == 0) g_signal = sig;
  g_cancel.store(true);
}
inline void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = phev_on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a wait for gnuplot wakes up
  for (int s : {SIGINT, SIGTERM, SIGHUP}) sigaction(s, &sa, nullptr);
  // a file-size limit (ulimit -f) makes a write fail with EFBIG, reported as any failed write
  // (the earlier results kept), instead of killing the run with its staging folder left behind
  std::signal(SIGXFSZ, SIG_IGN);
}
inline const char* signal_name(int s) {
  return s == SIGINT ? "SIGINT" : s == SIGTERM ? "SIGTERM" : s == SIGHUP ? "SIGHUP" : "a signal";
}

/// Thrown when a signal arrived; main() exits with 128 + the signal.
struct Interrupted {
  std::string phase;
};
inline std::string g_phase = "setup";

/// Test hook of the fault-injection suite (tests/phev_study_faults.sh):
/// PHEV_STUDY_TEST_SIGNAL=<phase>:<INT|TERM|HUP|KILL|STOP> makes the program send itself that
/// signal when the phase begins, so that a signal in a phase of a few milliseconds is tested
/// deterministically (STOP: the test changes the file system, then continues the run). Phases:
/// backward, forward, writing, plotting, commit (before the swap), swap (during it, signals
/// blocked), swap-aside-N / swap-in-N (after the N-th rename of the swap: KILL there leaves an
/// unfinished swap for the next run to undo), swap-done (the new manifest in place, the old set not
/// yet removed). A sweep has its own hook (PHEV_SWEEP_TEST_SIGNAL, sweep.hpp).
inline void phase(const std::string& name) {
  g_phase = name;
  const char* hook = std::getenv("PHEV_STUDY_TEST_SIGNAL");
  if (!hook) return;
  const std::string h = hook;
  const auto colon = h.find(':');
  if (h.substr(0, colon) != name) return;
  const std::string sig = colon == std::string::npos ? "INT" : h.substr(colon + 1);
  ::kill(::getpid(), sig == "TERM"   ? SIGTERM
                     : sig == "HUP"  ? SIGHUP
                     : sig == "KILL" ? SIGKILL
                     : sig == "STOP" ? SIGSTOP
                                     : SIGINT);
}
inline void check_signal() {
  if (g_signal) throw Interrupted{g_phase};
}

// ---- plots -------------------------------------------------------------------------------------

/// Outcome of drawing the plots.
enum class PlotOutcome { drawn, no_gnuplot, failed };

/// True when the staged plot `name` (.png or .svg) is whole: gnuplot exits 0 even when its
/// writes failed (a full disk, a file-size limit), leaving a file cut off. A PNG ends in its
/// IEND chunk, an SVG in its closing tag. `size` takes the file's size.
inline bool plot_complete(const OutputDir& out, const std::string& name, long long& size) {
  // (by descriptor: with the staging folder's path over PATH_MAX every plot was "incomplete,
  // 0 bytes: a full disk or a file-size limit")
  const int fd = ::openat(out.staging_fd(), name.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) return false;
  struct stat st {};
  char tail[64] = {};
  ssize_t n = -1;
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode)) {
    size = static_cast<long long>(st.st_size);
    const off_t from = st.st_size > 64 ? st.st_size - 64 : 0;
    n = ::pread(fd, tail, sizeof tail, from);
  }
  ::close(fd);
  if (n <= 0) return false;
  const std::string t(tail, static_cast<std::size_t>(n));
  const bool png = name.size() > 9 && name.compare(name.size() - 9, 9, ".png.part") == 0;
  return png ? t.size() >= 8 && t.compare(t.size() - 8, 8, "IEND\xAE\x42\x60\x82") == 0
             : t.find("</svg>") != std::string::npos;
}

/// The hint after a failed plot run.
inline std::string plot_hint(const std::string& problem) {
  if (problem.find("incomplete") != std::string::npos ||
      problem.find("file-size limit") != std::string::npos)
    return "free space in the output folder or raise the file-size limit (ulimit -f), or pass "
           "--no-plots";
  return "check the gnuplot installation (apt-get install gnuplot-nox), or pass --no-plots";
}

/// Adopts each staged plot of `outputs` (`<name>.part`) that is whole (plot_complete) into the
/// result set under its name, and drops the others; `kept`, `cut` (with their sizes) and
/// `missing` (not staged) take the names, comma-separated, `drawn` the kept ones.
inline void adopt_whole_plots(OutputDir& out, const std::vector<std::string>& outputs,
                              std::vector<std::string>* drawn, std::string& kept, std::string& cut,
                              std::string& missing) {
  const auto add = [](std::string& list, const std::string& item) {
    list += (list.empty() ? "" : ", ") + item;
  };
  for (const auto& f : outputs) {
    long long size = 0;
    if (!out.staged(f + ".part")) {
      add(missing, f);
      continue;
    }
    if (!plot_complete(out, f + ".part", size)) {
      add(cut, f + " (" + std::to_string(size) + " bytes)");
      out.unstage(f + ".part");
      continue;
    }
    out.adopt_staged(f + ".part", f);
    add(kept, f);
    if (drawn) drawn->push_back(f);
  }
}

/// Runs gnuplot on `script` (written as plots.gp into the staging folder): posix_spawnp with an
/// argument vector (no shell, so no path can inject a command), stdin /dev/null, output to
/// plots.log. Waits for it while watching for signals (a signal stops gnuplot and ends the run
/// with Interrupted). The script writes `<name>.part` files; each of `outputs` it wrote is
/// adopted into the result set under its name when it is whole (adopt_whole_plots), also when
/// gnuplot fails; each must be there (a gnuplot that exits 0 without writing one fails the
/// run); `drawn` takes the names.
inline PlotOutcome run_gnuplot(OutputDir& out, const std::string& script,
                               const std::vector<std::string>& outputs, std::string& problem,
                               std::vector<std::string>* drawn = nullptr) {
  out.write("plots.gp", script);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  // by descriptor, not path: a trial's --out of 4076 characters (the staging folder's path over
  // PATH_MAX) got "cannot start gnuplot: File name too long", and an --out renamed during the
  // run "gnuplot not found"
  posix_spawn_file_actions_addfchdir_np(&fa, out.staging_fd());
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, "plots.log", O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none, deflt;
  sigemptyset(&none);
  sigemptyset(&deflt);
  for (int s : {SIGINT, SIGTERM, SIGHUP, SIGPIPE, SIGXFSZ}) sigaddset(&deflt, s);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setsigdefault(&attr, &deflt);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
  char arg0[] = "gnuplot", arg1[] = "plots.gp";
  char* argv[] = {arg0, arg1, nullptr};
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, "gnuplot", &fa, &attr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  posix_spawnattr_destroy(&attr);
  if (rc == ENOENT) {
    out.unstage("plots.log");
    std::fprintf(stderr,
                 "phev_study: warning: gnuplot not found; no plots (the CSV and JSON results are "
                 "complete). Install it with: apt-get install gnuplot-nox\n");
    return PlotOutcome::no_gnuplot;
  }
  if (rc != 0) {
    out.unstage("plots.log");
    problem = std::string("cannot start gnuplot: ") + std::strerror(rc) +
              (rc == EAGAIN ? " (the process limit, ulimit -u, is reached)" : "");
    return PlotOutcome::failed;
  }
  phase("plotting");
  int status = 0;
  for (;;) {
    const pid_t w = ::waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (w < 0 && errno != EINTR) {
      problem = std::string("cannot wait for gnuplot: ") + std::strerror(errno);
      return PlotOutcome::failed;
    }
    if (g_signal) {
      ::kill(pid, SIGTERM);
      while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
      }
      check_signal();
    }
    const timespec ts{0, 10'000'000};
    ::nanosleep(&ts, nullptr);
  }
  check_signal();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    problem =
        WIFEXITED(status)
            ? "gnuplot failed with exit status " + std::to_string(WEXITSTATUS(status))
            : "gnuplot was killed by signal " + std::to_string(WTERMSIG(status)) + " (" +
                  ::strsignal(WTERMSIG(status)) +
                  (WTERMSIG(status) == SIGXFSZ ? ": the file-size limit, ulimit -f, was reached"
                                               : "") +
                  ")";
    // the plots it finished before it stopped are whole, and kept (a trial's file-size limit
    // cut off split.svg and dropped the seven plots gnuplot had finished with it)
    std::string kept, cut, missing;
    adopt_whole_plots(out, outputs, drawn, kept, cut, missing);
    if (kept.empty() && cut.empty()) {
      problem += "; it drew no plot";
    } else {
      problem += kept.empty() ? "; no plot is whole" : "; the whole plots are kept (" + kept + ")";
      if (!cut.empty()) problem += ", not the cut-off " + cut;
      if (!missing.empty()) problem += "; not drawn: " + missing;
    }
    return PlotOutcome::failed;
  }
  std::string kept, cut, missing;
  adopt_whole_plots(out, outputs, drawn, kept, cut, missing);
  if (!cut.empty() || !missing.empty()) {
    problem = "gnuplot exited normally but " +
              (cut.empty() ? std::string()
                           : "wrote incomplete plots, not kept: " + cut +
                                 " (its writes failed: a full disk or a file-size limit)") +
              (cut.empty() || missing.empty() ? "" : ", and ") +
              (missing.empty() ? std::string() : "did not write " + missing);
    return PlotOutcome::failed;
  }
  out.unstage("plots.log");
  return PlotOutcome::drawn;
}

/// After a failed gnuplot run: keeps plots.log in the result set when it may, and says where it
/// is (or why it is not kept) in `problem`.
inline void keep_plot_log(OutputDir& out, std::string& problem) {
  if (!out.staged("plots.log")) return;
  // gnuplot said nothing (killed by the file-size limit): no empty log to be sent to (a trial's
  // message said "see plots.log", which was empty)
  if (!out.staged("plots.log", true)) {
    out.unstage("plots.log");
    problem += "; gnuplot printed no message";
    return;
  }
  if (out.can_replace("plots.log")) {
    out.adopt_staged("plots.log", "plots.log");
    problem += "; see " + (out.path() / "plots.log").string();
  } else {
    problem += " (its messages are not kept: " + (out.path() / "plots.log").string() +
               " is a file phev_study did not create)";
  }
}

}  // namespace phev
