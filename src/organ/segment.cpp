// Organ selection (paper Sec. 2, "organs are segmented from CT"): by label value, or by an intensity
// window with connected-component selection, then optional morphological clean-up.
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "lapsph/organ/volume.h"

namespace lapsph {
namespace {

std::string num(double v) { return format_number(v); }

// Visits the 6 face neighbours of voxel (i, j, k) that lie inside the volume.
template <class F>
void for_face_neighbours(const Volume& v, std::int64_t i, std::int64_t j, std::int64_t k, F&& f) {
  if (i > 0) f(v.index(i - 1, j, k));
  if (i + 1 < v.dims[0]) f(v.index(i + 1, j, k));
  if (j > 0) f(v.index(i, j - 1, k));
  if (j + 1 < v.dims[1]) f(v.index(i, j + 1, k));
  if (k > 0) f(v.index(i, j, k - 1));
  if (k + 1 < v.dims[2]) f(v.index(i, j, k + 1));
}

// One 6-connected dilation (grow = true) or erosion of the mask; outside the volume counts as outside.
void grow_or_shrink(const Volume& v, std::vector<std::uint8_t>& inside, bool grow) {
  const std::vector<std::uint8_t> before = inside;
  for (std::int64_t k = 0; k < v.dims[2]; ++k)
    for (std::int64_t j = 0; j < v.dims[1]; ++j)
      for (std::int64_t i = 0; i < v.dims[0]; ++i) {
        const auto at = static_cast<std::size_t>(v.index(i, j, k));
        if (before[at] == (grow ? 1 : 0)) continue;
        const bool border = i == 0 || j == 0 || k == 0 || i + 1 == v.dims[0] || j + 1 == v.dims[1] || k + 1 == v.dims[2];
        bool any_other = !grow && border;
        for_face_neighbours(v, i, j, k, [&](std::int64_t n) { any_other |= before[static_cast<std::size_t>(n)] == (grow ? 1 : 0); });
        if (any_other) inside[at] = grow ? 1 : 0;
      }
}

std::string labels_present(const Volume& v) {
  std::set<long> present;
  for (float x : v.values) present.insert(std::lround(x));
  std::ostringstream s;
  int shown = 0;
  for (long p : present) {
    if (shown++ == 40) { s << ", ..."; break; }
    s << (shown > 1 ? ", " : "") << p;
  }
  return s.str();
}

}  // namespace

bool OrganMask::contains(const Vec3& p) const {
  const Vec3 f = volume->linear.inverse() * (p - volume->origin);
  const std::int64_t i = std::llround(f.x()), j = std::llround(f.y()), k = std::llround(f.z());
  if (i < 0 || j < 0 || k < 0 || i >= volume->dims[0] || j >= volume->dims[1] || k >= volume->dims[2]) return false;
  return inside[static_cast<std::size_t>(volume->index(i, j, k))] != 0;
}

Vec3 OrganMask::centroid() const {
  const Volume& v = *volume;
  Vec3 sum = Vec3::Zero();
  for (std::int64_t k = 0; k < v.dims[2]; ++k)
    for (std::int64_t j = 0; j < v.dims[1]; ++j)
      for (std::int64_t i = 0; i < v.dims[0]; ++i)
        if (inside[static_cast<std::size_t>(v.index(i, j, k))]) sum += Vec3(static_cast<double>(i), static_cast<double>(j), static_cast<double>(k));
  return voxels ? v.position(sum.x() / static_cast<double>(voxels), sum.y() / static_cast<double>(voxels), sum.z() / static_cast<double>(voxels))
                : Vec3(Vec3::Zero());
}

void update_mask_measures(OrganMask& m) {
  const Volume& v = *m.volume;
  std::array<std::int64_t, 3> lo{v.dims}, hi{-1, -1, -1};
  m.voxels = 0;
  for (std::int64_t k = 0; k < v.dims[2]; ++k)
    for (std::int64_t j = 0; j < v.dims[1]; ++j)
      for (std::int64_t i = 0; i < v.dims[0]; ++i) {
        if (!m.inside[static_cast<std::size_t>(v.index(i, j, k))]) continue;
        ++m.voxels;
        const std::int64_t idx[3] = {i, j, k};
        for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], idx[a]), hi[a] = std::max(hi[a], idx[a]);
      }
  m.volume_m3 = static_cast<double>(m.voxels) * v.voxel_volume();
  m.lo = Vec3::Constant(1e300), m.hi = Vec3::Constant(-1e300);
  if (m.voxels == 0) { m.lo = m.hi = Vec3::Zero(); return; }
  for (int c = 0; c < 8; ++c) {  // patient-frame bounds of the selected voxels' corners
    const Vec3 corner((c & 1 ? hi[0] : lo[0]) + (c & 1 ? 0.5 : -0.5), (c & 2 ? hi[1] : lo[1]) + (c & 2 ? 0.5 : -0.5),
                      (c & 4 ? hi[2] : lo[2]) + (c & 4 ? 0.5 : -0.5));
    const Vec3 p = v.position(corner.x(), corner.y(), corner.z());
    m.lo = m.lo.cwiseMin(p), m.hi = m.hi.cwiseMax(p);
  }
}

Expected<OrganMask> select_label(const Volume& v, int label, const std::string& scene_file, const std::string& path) {
  OrganMask m;
  m.volume = &v;
  m.inside.resize(v.values.size());
  for (std::size_t a = 0; a < v.values.size(); ++a) m.inside[a] = std::lround(v.values[a]) == label;
  update_mask_measures(m);
  if (m.voxels == 0)
    return bad_input(scene_file, path, "label " + std::to_string(label) + " is not in " + v.file + " (an empty mask); labels present: " + labels_present(v));
  return m;
}

Expected<OrganMask> select_window(const Volume& v, const WindowSelection& w, const std::string& scene_file, const std::string& path) {
  if (!(w.lo <= w.hi)) return bad_input(scene_file, path + ".window", "expected [low, high] with low <= high, found [" + num(w.lo) + ", " + num(w.hi) + "]");
  OrganMask m;
  m.volume = &v;
  m.inside.resize(v.values.size());
  for (std::size_t a = 0; a < v.values.size(); ++a) m.inside[a] = v.values[a] >= w.lo && v.values[a] <= w.hi;
  if (w.component != WindowSelection::kAll) {
    // 6-connected components by flood fill, numbered in voxel order (deterministic)
    std::vector<std::int32_t> component(v.values.size(), -1);
    std::vector<std::int64_t> size, stack;
    for (std::int64_t start = 0; start < v.count(); ++start) {
      if (!m.inside[static_cast<std::size_t>(start)] || component[static_cast<std::size_t>(start)] >= 0) continue;
      const auto id = static_cast<std::int32_t>(size.size());
      size.push_back(0);
      stack.assign(1, start);
      component[static_cast<std::size_t>(start)] = id;
      while (!stack.empty()) {
        const std::int64_t at = stack.back();
        stack.pop_back();
        ++size.back();
        const std::int64_t i = at % v.dims[0], j = (at / v.dims[0]) % v.dims[1], k = at / (v.dims[0] * v.dims[1]);
        for_face_neighbours(v, i, j, k, [&](std::int64_t n) {
          if (m.inside[static_cast<std::size_t>(n)] && component[static_cast<std::size_t>(n)] < 0)
            component[static_cast<std::size_t>(n)] = id, stack.push_back(n);
        });
      }
    }
    std::int32_t keep = -1;
    if (w.component == WindowSelection::kLargest) {
      for (std::size_t c = 0; c < size.size(); ++c)
        if (keep < 0 || size[c] > size[static_cast<std::size_t>(keep)]) keep = static_cast<std::int32_t>(c);
    } else {
      const Vec3 f = v.linear.inverse() * (w.seed - v.origin);
      const std::int64_t i = std::llround(f.x()), j = std::llround(f.y()), k = std::llround(f.z());
      std::ostringstream where;
      where << "(" << w.seed.x() << ", " << w.seed.y() << ", " << w.seed.z() << ") m";
      const std::string at = where.str();
      if (i < 0 || j < 0 || k < 0 || i >= v.dims[0] || j >= v.dims[1] || k >= v.dims[2])
        return bad_input(scene_file, path + ".seed", "the seed " + at + " lies outside the volume " + v.file);
      const auto s = static_cast<std::size_t>(v.index(i, j, k));
      if (!m.inside[s])
        return bad_input(scene_file, path + ".seed", "the seed " + at + " lies at " + num(v.values[s]) + ", outside the window [" + num(w.lo) + ", " + num(w.hi) + "]");
      keep = component[s];
    }
    for (std::size_t a = 0; a < m.inside.size(); ++a) m.inside[a] = keep >= 0 && component[a] == keep;
  }
  update_mask_measures(m);
  if (m.voxels == 0)
    return bad_input(scene_file, path + ".window", "no voxel of " + v.file + " lies in [" + num(w.lo) + ", " + num(w.hi) + "] (an empty mask)");
  return m;
}

Status clean_mask(OrganMask& m, int opening, int closing, const std::string& scene_file, const std::string& path) {
  const Volume& v = *m.volume;
  for (int r = 0; r < opening; ++r) grow_or_shrink(v, m.inside, false);
  for (int r = 0; r < opening; ++r) grow_or_shrink(v, m.inside, true);
  for (int r = 0; r < closing; ++r) grow_or_shrink(v, m.inside, true);
  for (int r = 0; r < closing; ++r) grow_or_shrink(v, m.inside, false);
  update_mask_measures(m);
  if (m.voxels == 0)
    return bad_input(scene_file, path + ".opening", "an opening of " + std::to_string(opening) + " voxels removes the whole organ (an empty mask)");
  return Ok{};
}

}  // namespace lapsph
