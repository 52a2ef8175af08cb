// Primitive shapes and their lattice sampling (see include/lapsph/build/sampling.h).
#include "lapsph/build/sampling.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace lapsph {

bool Shape::contains(const Vec3& p) const {
  const Vec3 d = p - center;
  switch (type) {
    case Type::kBox:
      return std::abs(d.x()) <= 0.5 * size.x() && std::abs(d.y()) <= 0.5 * size.y() &&
             std::abs(d.z()) <= 0.5 * size.z();
    case Type::kSphere:
      return d.squaredNorm() <= radius * radius;
    case Type::kCylinder: {
      const double along = d.dot(axis);
      return std::abs(along) <= 0.5 * length && (d - along * axis).squaredNorm() <= radius * radius;
    }
  }
  return false;
}

double Shape::volume() const {
  switch (type) {
    case Type::kBox: return size.x() * size.y() * size.z();
    case Type::kSphere: return 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
    case Type::kCylinder: return std::numbers::pi * radius * radius * length;
  }
  return 0.0;
}

void Shape::bounds(Vec3& lo, Vec3& hi) const {
  Vec3 half = Vec3::Zero();
  switch (type) {
    case Type::kBox: half = 0.5 * size; break;
    case Type::kSphere: half = Vec3::Constant(radius); break;
    case Type::kCylinder:
      // extent of a disc of radius r with normal a along axis i is r * sqrt(1 - a_i^2)
      for (int i = 0; i < 3; ++i)
        half[i] = 0.5 * length * std::abs(axis[i]) + radius * std::sqrt(std::max(0.0, 1.0 - axis[i] * axis[i]));
      break;
  }
  lo = center - half;
  hi = center + half;
}

std::string Shape::describe() const {
  std::ostringstream s;
  switch (type) {
    case Type::kBox: s << "box " << size.x() << " x " << size.y() << " x " << size.z() << " m"; break;
    case Type::kSphere: s << "sphere r " << radius << " m"; break;
    case Type::kCylinder: s << "cylinder r " << radius << " m, length " << length << " m"; break;
  }
  return s.str();
}

long long lattice_points_per_axis(double extent, double spacing) {
  return std::max(1LL, std::llround(extent / spacing));
}

double lattice_count_bound(const Shape& shape, double spacing) {
  Vec3 lo, hi;
  shape.bounds(lo, hi);
  double n = 1.0;
  for (int i = 0; i < 3; ++i) n *= static_cast<double>(lattice_points_per_axis(hi[i] - lo[i], spacing));
  return n;
}

std::vector<Vec3> sample_lattice(const Shape& shape, double spacing) {
  Vec3 lo, hi;
  shape.bounds(lo, hi);
  // m points per axis, centred on the bounding box: a box whose edges are whole multiples of dx
  // gets exactly its volume, and every shape's sampling is symmetric about its centre
  long long m[3];
  Vec3 first;
  for (int i = 0; i < 3; ++i) {
    m[i] = lattice_points_per_axis(hi[i] - lo[i], spacing);
    first[i] = 0.5 * (lo[i] + hi[i]) - 0.5 * static_cast<double>(m[i] - 1) * spacing;
  }
  std::vector<Vec3> points;
  // z-major, then y, then x: the particle order is part of the Model and of the state hash
  for (long long k = 0; k < m[2]; ++k)
    for (long long j = 0; j < m[1]; ++j)
      for (long long i = 0; i < m[0]; ++i) {
        const Vec3 p = first + spacing * Vec3(static_cast<double>(i), static_cast<double>(j), static_cast<double>(k));
        if (shape.contains(p)) points.push_back(p);
      }
  return points;
}

}  // namespace lapsph
