#pragma once
// Shared set-up of the benchmarks: the reference HEV and a window of the JN-1015 cycle.

#include <cstdlib>
#include <string>
#include <vector>

#include <dpems/hev/parallel_hev.hpp>
#include <phev_study/studies.hpp>

namespace bench {

inline const dpems::hev::ParallelHev& hev() {
  static const auto h = dpems::hev::ParallelHev::load(DPEMS_DATA_DIR);
  return h;
}

/// Stages of the benchmark cycle: DPEMS_BENCH_STAGES (default 100) stages of JN-1015 from
/// stage 500 on (the 10-15 mode's fast part: driving, braking and stops). Rates per evaluation
/// do not depend on the number of stages.
inline std::size_t stages() {
  const char* e = std::getenv("DPEMS_BENCH_STAGES");
  const long n = e ? std::atol(e) : 100;
  return n > 0 ? static_cast<std::size_t>(n) : 100;
}

inline dpems::hev::DriveCycle cycle() {
  auto c = dpems::hev::load_cycle(std::string(DPEMS_DATA_DIR) + "/cycles/jn1015_with_gears.csv");
  const std::size_t n = std::min<std::size_t>(stages(), c.size() - 500);
  c.stages = std::vector<dpems::hev::CycleStage>(c.stages.begin() + 500,
                                                 c.stages.begin() + 500 + static_cast<long>(n));
  return c;
}

/// Settings with wide targets so that every size has a feasible optimum on the window.
inline dpems::hev::StudySettings settings(std::size_t soc, std::size_t temp, std::size_t ctrl) {
  dpems::hev::StudySettings s;
  s.soc_points = soc;
  s.temp_points = temp;
  s.control_points = ctrl;
  s.soc_final_lo = 0.4;
  s.soc_final_hi = 0.7;
  s.temp_final_lo_C = 10;
  s.temp_final_hi_C = 30;
  return s;
}

}  // namespace bench
