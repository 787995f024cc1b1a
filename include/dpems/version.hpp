#pragma once
/// \file version.hpp
/// Library version.

/// Major version (incompatible API changes).
#define DPEMS_VERSION_MAJOR 0
/// Minor version (compatible additions).
#define DPEMS_VERSION_MINOR 1
/// Patch version (fixes).
#define DPEMS_VERSION_PATCH 0

namespace dpems {
/// "major.minor.patch"
inline constexpr const char* version = "0.1.0";
}  // namespace dpems
