// The engine's small fixed-size maths: Eigen vectors and matrices in double precision, SI units.
// (Geometry gives Vec3::cross; without it a cross product compiles and fails to link.)
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace lapsph {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// Padded to four rows for the SPH inner loops: one SIMD register per vector or column (AVX), so a
// 3x3 product is three fused multiply-adds. The fourth row is zero and never read back.
using Vec4 = Eigen::Vector4d;
using Vec4f = Eigen::Vector4f;
using Mat43 = Eigen::Matrix<double, 4, 3>;

}  // namespace lapsph
