#pragma once
/// @file message.h
/// @brief Pieces of the messages sinew::Error carries; private to sinew_core.
///
/// One definition, so every message names a point the same way ("near (x, y, z)", four
/// significant digits: enough for the user to find the place, short enough to read).
#include <Eigen/Core>

#include <sstream>
#include <string>

namespace sinew::detail {

/// A world point as "(x, y, z)", 4 significant digits.
inline std::string fmt(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s.precision(4);
  s << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}

}  // namespace sinew::detail
