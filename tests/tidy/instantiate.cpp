// One translation unit that includes every public header and instantiates the engine for a 1-,
// 2- and 3-state model, a vector step and the HEV models, so that clang-tidy sees the template
// code.
#include <dpems/dpems.hpp>
#include <dpems/simd.hpp>
#include <phev_study/studies.hpp>

#include "../models.hpp"

namespace {
namespace ds = dpems::simd;
/// A plain model with a vector step (a template over the number type).
struct VectorTank {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using Exogenous = testmodels::None;
  ds::UniformTable1D gain{dpems::Axis::uniform(0, 1, 3), {1.0, 0.5, 0.25}, "gain"};
  template <class T>
  DPEMS_SIMD_INLINE ds::Result<1, T> step(const ds::State<1, T>& x, const dpems::Control<1>& u,
                                          const Exogenous&, const dpems::Stage&) const {
    const T n = x[0] + 0.1 * u[0] * gain.clamped(x[0]);
    return {.next = {n}, .cost = ds::exp(u[0] * x[0]), .feasible = (n >= 0.0) && (n <= 1.0)};
  }
};
}  // namespace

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
  const dpems::Problem<VectorTank> vt{
      .states = dpems::Grid<1>(dpems::Axis::uniform(0, 1, 41)),
      .controls = dpems::ControlGrid<1>(dpems::Axis::uniform(-1, 1, 5)),
      .exogenous = std::vector<None>(20)};
  const auto v = dpems::solve(vt, {0.5});
  const auto hev = dpems::hev::ParallelHev::load(DPEMS_DATA_DIR);
  auto cyc = dpems::hev::load_cycle(std::string(DPEMS_DATA_DIR) + "/cycles/jn1015.csv");
  dpems::hev::ShiftRule{}.apply(cyc);
  dpems::hev::StudySettings st;
  st.soc_points = 11;
  const auto c = dpems::hev::run_study_a(hev, cyc, st);
  return (a.ok() ? 0 : 1) + (b.ok() ? 0 : 2) + (c.status == dpems::Status::optimal ? 0 : 4) +
         (v.ok() ? 0 : 8);
}
