// The engine's small fixed-size maths: Eigen vectors and matrices in double precision, SI units.
// (Geometry gives Vec3::cross; without it a cross product compiles and fails to link.)
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace lapsph {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

}  // namespace lapsph
