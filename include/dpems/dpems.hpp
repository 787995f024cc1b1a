#pragma once
/// \file dpems.hpp
/// Umbrella header of dpems: dynamic programming over N-dimensional state grids. The Eigen
/// views of results are in <dpems/eigen.hpp> (not included here: a program that uses no Eigen
/// needs none).

#include "dpems/concepts.hpp"
#include "dpems/error.hpp"
#include "dpems/grid.hpp"
#include "dpems/interpolation.hpp"
#include "dpems/options.hpp"
#include "dpems/problem.hpp"
#include "dpems/solution.hpp"
#include "dpems/solve.hpp"
#include "dpems/version.hpp"
