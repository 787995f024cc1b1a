// One translation unit that includes every public header and instantiates the engine for a 1-,
// 2- and 3-state model and the HEV models, so that clang-tidy sees the template code.
#include <dpems/dpems.hpp>
#include <phev_study/studies.hpp>

#include "../models.hpp"

int main() {
  using namespace testmodels;
  const dpems::Problem<TwoTanksSplit> tanks{
      .states = dpems::Grid<2>(dpems::Axis::uniform(0, 1, 11), dpems::Axis::uniform(0, 1, 11)),
      .controls =
          dpems::ControlGrid<2>(dpems::Axis::uniform(0, 1, 5), dpems::Axis::uniform(0, 1, 5)),
      .exogenous = std::vector<None>(200),
      .dt_s = {0.01},
      .target = {{0.5, 0.5}, {1.0, 1.0}}};
  const auto a = dpems::solve(tanks, {0.0, 0.0});
  const dpems::Problem<Lattice<3, 2>> lat{
      .states = dpems::Grid<3>(dpems::Axis::uniform(0, 3, 4), dpems::Axis::uniform(0, 3, 4),
                               dpems::Axis::uniform(0, 3, 4)),
      .controls =
          dpems::ControlGrid<2>(dpems::Axis::uniform(0, 1, 2), dpems::Axis::uniform(0, 1, 2)),
      .exogenous = std::vector<Lattice<3, 2>::Exogenous>(2)};
  const auto b = dpems::solve(lat, {1.0, 1.0, 1.0});
  const auto hev = dpems::hev::ParallelHev::load(DPEMS_DATA_DIR);
  auto cyc = dpems::hev::load_cycle(std::string(DPEMS_DATA_DIR) + "/cycles/jn1015.csv");
  dpems::hev::ShiftRule{}.apply(cyc);
  dpems::hev::StudySettings st;
  st.soc_points = 11;
  const auto c = dpems::hev::run_study_a(hev, cyc, st);
  return (a.ok() ? 0 : 1) + (b.ok() ? 0 : 2) + (c.status == dpems::Status::optimal ? 0 : 4);
}
