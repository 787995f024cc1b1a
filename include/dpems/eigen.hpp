#pragma once
/// \file eigen.hpp
/// Views of dpems results as Eigen matrices, for analysis and plotting code built on Eigen.
/// (The engine's hot loop works on plain arrays; see docs/performance.md.)

#include <Eigen/Core>
#include <cstddef>

#include "dpems/error.hpp"
#include "dpems/solution.hpp"

namespace dpems {

/// States of a trajectory as a (stages+1) x N matrix, one row per stage.
template <std::size_t N, std::size_t M>
Eigen::MatrixXd states_matrix(const Solution<N, M>& s) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(s.states.size()), static_cast<Eigen::Index>(N));
  for (std::size_t k = 0; k < s.states.size(); ++k)
    for (std::size_t i = 0; i < N; ++i)
      m(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(i)) = s.states[k][i];
  return m;
}

/// Controls of a trajectory as a stages x M matrix.
template <std::size_t N, std::size_t M>
Eigen::MatrixXd controls_matrix(const Solution<N, M>& s) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(s.controls.size()), static_cast<Eigen::Index>(M));
  for (std::size_t k = 0; k < s.controls.size(); ++k)
    for (std::size_t j = 0; j < M; ++j)
      m(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(j)) = s.controls[k][j];
  return m;
}

/// The stage-k cost-to-go of a two-state problem as an n0 x n1 read-only map (axis 0 = rows).
/// Needs the tables kept (Options::keep_cost_to_go) for k > 0.
template <std::size_t M>
Eigen::Map<const Eigen::MatrixXd> cost_to_go_map(const BackwardResult<2, M>& b, std::size_t k) {
  const double* t = nullptr;
  if (k == 0)
    t = b.cost0.data();
  else if (k <= b.stages && k < b.cost.size() && !b.cost[k].empty())
    t = b.cost[k].data();
  if (!t)
    detail::fail_input(
        "cost_to_go_map",
        std::string("a stage whose cost-to-go was kept (0..") + std::to_string(b.stages) + ")",
        std::string("stage ") + std::to_string(k),
        "set Options::keep_cost_to_go = true (or keep_last_stages) for backward()");
  return {t, static_cast<Eigen::Index>(b.states.extent(0)),
          static_cast<Eigen::Index>(b.states.extent(1))};
}

}  // namespace dpems
