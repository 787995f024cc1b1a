// Resources: a process limit that refuses worker threads, and the memory estimate against the
// peak resident memory a solve really takes. Each case runs in a forked child (a limit, or a
// clean peak-memory count) watched by the parent with a deadline, so a hang fails the test.

#include <fcntl.h>
#include <pwd.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <dpems/dpems.hpp>

#include "models.hpp"

using dpems::Axis;
using testmodels::None;

namespace {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool sanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool sanitized = true;
#else
constexpr bool sanitized = false;
#endif
#else
constexpr bool sanitized = false;
#endif

/// Runs `child` in a forked process and returns what it wrote to its pipe ("" when it died or
/// overran `seconds`).
std::string in_child(const std::function<std::string()>& child, int seconds) {
  int fd[2];
  REQUIRE(::pipe(fd) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::close(fd[0]);
    std::string out;
    try {
      out = child();
    } catch (const std::exception& e) {
      out = std::string("exception: ") + e.what();
    }
    (void)!::write(fd[1], out.data(), out.size());
    ::_exit(0);
  }
  ::close(fd[1]);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  int status = 0;
  for (;;) {
    const pid_t w = ::waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (std::chrono::steady_clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      ::close(fd[0]);
      FAIL("the child did not finish within " << seconds << " s (a hang)");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = ::read(fd[0], buf, sizeof buf)) > 0;)
    out.append(buf, static_cast<size_t>(n));
  ::close(fd[0]);
  REQUIRE(WIFEXITED(status));
  return out;
}

/// A problem large enough that the automatic choice would use every thread.
dpems::Problem<testmodels::TwoTanksSplit> tanks_problem() {
  return {.states = dpems::Grid<2>(Axis::uniform(0, 1, 201), Axis::uniform(0, 1, 101)),
          .controls = dpems::ControlGrid<2>(Axis::uniform(0, 1, 11), Axis::uniform(0, 1, 11)),
          .exogenous = std::vector<None>(6),
          .dt_s = {0.5},
          .target = {{0.5, 0.5}, {0.6, 0.6}}};
}

/// Tasks (threads) of the real user `uid`, counted in /proc.
std::size_t tasks_of(uid_t uid) {
  std::size_t n = 0;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/proc", ec)) {
    const std::string name = e.path().filename().string();
    if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream st(e.path() / "status");
    std::string line;
    bool mine = false;
    std::size_t threads = 0;
    while (std::getline(st, line)) {
      if (line.rfind("Uid:", 0) == 0) mine = std::stoul(line.substr(4)) == uid;
      if (line.rfind("Threads:", 0) == 0) threads = std::stoul(line.substr(8));
    }
    if (mine) n += threads;
  }
  return n;
}

}  // namespace

TEST_CASE("a thread pool the system limits runs on the workers it got, and never hangs",
          "[resources]") {
  const auto p = tanks_problem();
  const auto single = dpems::backward(p, {.threads = 1});
  // extra = 0: no worker starts; extra = 2: two start, the third is refused
  for (const int extra : {0, 2}) {
    INFO("room for " << extra << " more task(s) under the process limit");
    const std::string out = in_child(
        [&] {
          // RLIMIT_NPROC binds ordinary users, not root: drop to nobody first
          if (::getuid() == 0) {
            const passwd* nobody = ::getpwnam("nobody");
            if (!nobody || ::setgid(nobody->pw_gid) != 0 || ::setuid(nobody->pw_uid) != 0)
              return std::string("skip: cannot become nobody");
          }
          const rlim_t n = static_cast<rlim_t>(tasks_of(::getuid())) + static_cast<rlim_t>(extra);
          const rlimit lim{n, n};
          if (::setrlimit(RLIMIT_NPROC, &lim) != 0) return std::string("skip: setrlimit");
          const auto b = dpems::backward(p, {.threads = 8});
          const bool same = b.cost0 == single.cost0 && b.reachable == single.reachable;
          return std::to_string(b.diagnostics.threads) + " " +
                 std::to_string(b.diagnostics.threads_requested) + " " + (same ? "same" : "diff");
        },
        120);
    if (out.rfind("skip", 0) == 0) {
      WARN(out);
      continue;
    }
    INFO("child: " << out);
    unsigned got = 0, asked = 0;
    char same[8] = {};
    REQUIRE(std::sscanf(out.c_str(), "%u %u %7s", &got, &asked, same) == 3);
    CHECK(asked == 8);
    CHECK(got >= 1);
    CHECK(got <= static_cast<unsigned>(1 + extra));
    CHECK(std::string(same) == "same");  // bit-identical whatever the thread count
  }
}

namespace {
/// Peak resident bytes of a solve in a fresh child: the peak counter is reset after the
/// problem is built, so the figure is what the solve added.
std::size_t measured_peak(const std::function<std::size_t()>& solve_and_estimate,
                          std::size_t& estimate) {
  const std::string out = in_child(
      [&] {
        const auto rss = [](const char* key) {
          std::ifstream st("/proc/self/status");
          std::string line;
          while (std::getline(st, line))
            if (line.rfind(key, 0) == 0) return std::stoull(line.substr(std::strlen(key))) * 1024;
          return 0ULL;
        };
        std::ofstream("/proc/self/clear_refs") << "5";  // reset VmHWM to the current RSS
        const unsigned long long before = rss("VmRSS:");
        const std::size_t est = solve_and_estimate();
        const unsigned long long peak = rss("VmHWM:");
        return std::to_string(peak - before) + " " + std::to_string(est);
      },
      300);
  unsigned long long used = 0, est = 0;
  REQUIRE(std::sscanf(out.c_str(), "%llu %llu", &used, &est) == 2);
  estimate = static_cast<std::size_t>(est);
  return static_cast<std::size_t>(used);
}
}  // namespace

TEST_CASE("an explicit thread count is capped at one thread a segment, not reported as refused",
          "[threads][session23]") {
  // 21 points: one segment a stage, so one thread; threads_requested is the count asked of the
  // system (it kept the 8 asked, and phev_study then blamed a process limit for the one thread)
  const dpems::Problem<testmodels::Integrator> p{
      .states = dpems::Grid<1>(Axis::uniform(0, 1, 21)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(-0.25, 0.25, 5)),
      .exogenous = std::vector<None>(10)};
  const auto one = dpems::backward(p, {.threads = 1});
  const auto b = dpems::backward(p, {.threads = 8});
  CHECK(b.diagnostics.threads == 1);
  CHECK(b.diagnostics.threads_requested == 1);
  CHECK(b.cost0 == one.cost0);
  // 600 points of 2 x 256-point segments and one of 88: three threads at most
  const dpems::Problem<testmodels::Integrator> q{
      .states = dpems::Grid<1>(Axis::uniform(0, 1, 600)),
      .controls = dpems::ControlGrid<1>(Axis::uniform(-0.25, 0.25, 5)),
      .exogenous = std::vector<None>(10)};
  const auto c = dpems::backward(q, {.threads = 8});
  CHECK(c.diagnostics.threads_requested == 3);
  CHECK(c.diagnostics.threads <= 3);
}

TEST_CASE("the memory estimate is within 20 % of the measured peak, short and long horizons",
          "[resources][memory]") {
  if (sanitized) {
    WARN("skipped: a sanitizer's shadow memory and redzones inflate the resident memory");
    return;
  }
  SECTION("a two-state grid, 40 stages, every table kept (value-based forward)") {
    const auto p = [] {
      auto q = tanks_problem();
      q.states = dpems::Grid<2>(Axis::uniform(0, 1, 601), Axis::uniform(0, 1, 301));
      q.exogenous.assign(40, None{});
      return q;
    }();
    std::size_t est = 0;
    const std::size_t used = measured_peak(
        [&] {
          const dpems::Options o{.forward = dpems::ForwardMode::value, .threads = 2};
          (void)dpems::solve(p, {0.2, 0.3}, o);
          return dpems::estimate_memory(
                     p,
                     {.forward = dpems::ForwardMode::value, .threads = 2, .keep_cost_to_go = true})
              .total();
        },
        est);
    INFO("estimated " << est << " bytes, measured peak " << used << " bytes");
    CHECK(std::abs(static_cast<double>(est) - static_cast<double>(used)) <= 0.2 * used);
  }
  SECTION("10^6 stages on 5 points") {
    const dpems::Problem<testmodels::Integrator> p{
        .states = dpems::Grid<1>(Axis::uniform(0, 1, 5)),
        .controls = dpems::ControlGrid<1>(Axis::uniform(-0.25, 0.25, 3)),
        .exogenous = std::vector<None>(1000000)};
    std::size_t est = 0;
    const std::size_t used = measured_peak(
        [&] {
          const dpems::Options o{.forward = dpems::ForwardMode::policy, .threads = 1};
          (void)dpems::solve(p, {0.5}, o);
          return dpems::estimate_memory(p, o).total();
        },
        est);
    INFO("estimated " << est << " bytes, measured peak " << used << " bytes");
    CHECK(std::abs(static_cast<double>(est) - static_cast<double>(used)) <= 0.2 * used);
  }
}

TEST_CASE("kept tables: one block, a slot per stage, deep copies, large blocks on huge pages",
          "[resources][memory]") {
  SECTION("a tail of stages kept") {
    dpems::StageTables t(9, 5, 7);  // stages 0..9, tables for 7, 8, 9
    REQUIRE(t.size() == 10);
    REQUIRE(t.first() == 7);
    for (std::size_t k = 0; k < 7; ++k) REQUIRE(t[k].empty());
    REQUIRE(t[10].empty());  // past the end: empty, not out of bounds
    for (std::size_t k = 7; k < 10; ++k) {
      REQUIRE(t[k].size() == 5);
      for (std::size_t q = 0; q < 5; ++q) t[k][q] = static_cast<double>(10 * k + q);
    }
    REQUIRE(t[8][3] == 83.0);
    REQUIRE(t[9].data() == t[7].data() + 10);  // one block
    REQUIRE(t.bytes() >= 15 * sizeof(double));
    const dpems::StageTables u = t;  // a copy owns its own block
    REQUIRE(u == t);
    REQUIRE(u[8].data() != t[8].data());
    t[8][3] = -1.0;
    REQUIRE_FALSE(u == t);
    REQUIRE(u[8][3] == 83.0);
    dpems::StageTables m = std::move(t);
    REQUIRE(m[8][3] == -1.0);
    REQUIRE(dpems::StageTables{}.empty());
    REQUIRE(dpems::StageTables{}[0].empty());
  }
  SECTION("a block of 4 MiB or more is aligned to 2 MiB and counted whole in bytes()") {
    const std::size_t points = 100001;  // 11 stages: 8.8 MB
    dpems::StageTables t(10, points, 0);
    REQUIRE(reinterpret_cast<std::uintptr_t>(t[0].data()) % (std::size_t{2} << 20) == 0);
    REQUIRE(t.bytes() % (std::size_t{2} << 20) == 0);
    REQUIRE(t.bytes() >= 11 * points * sizeof(double));
    REQUIRE(t.bytes() < 11 * points * sizeof(double) + (std::size_t{2} << 20));
    for (std::size_t k = 0; k <= 10; ++k) std::fill(t[k].begin(), t[k].end(), double(k));
    REQUIRE(t[10][points - 1] == 10.0);
  }
  SECTION("the kept tail of a solve equals the same stages of a solve that keeps them all") {
    const auto p = [] {
      auto q = tanks_problem();
      q.exogenous.assign(12, None{});
      return q;
    }();
    dpems::Options all;
    all.keep_cost_to_go = true;
    dpems::Options tail;
    tail.keep_last_stages = 4;
    const auto a = dpems::backward(p, all), b = dpems::backward(p, tail);
    REQUIRE(a.has_cost_tables());
    REQUIRE_FALSE(b.has_cost_tables());
    REQUIRE(b.cost.size() == 13);
    REQUIRE(b.cost.first() == 9);
    for (std::size_t k = 0; k <= 12; ++k) {
      REQUIRE(b.has_cost_table(k) == (k >= 9));
      if (k < 9) continue;
      REQUIRE(std::vector<double>(a.cost[k].begin(), a.cost[k].end()) ==
              std::vector<double>(b.cost[k].begin(), b.cost[k].end()));
      REQUIRE(std::vector<double>(a.level[k].begin(), a.level[k].end()) ==
              std::vector<double>(b.level[k].begin(), b.level[k].end()));
    }
  }
}
