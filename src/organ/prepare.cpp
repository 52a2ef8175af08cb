// The organ preparation pipeline (paper Sec. 2), one function from source to prepared organ:
//   read -> select (label, or window + component) -> clean up -> sample particles
//   -> surface (marching tetrahedra + Taubin, or the mesh itself) -> decimate -> skin weights (eq. 12)
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "lapsph/engine/hash.h"
#include "lapsph/organ/mesh.h"
#include "lapsph/organ/prepare.h"

namespace lapsph {
namespace {

std::string num(double v) { return format_number(v, 17); }

// "bodies[1]" + "volume" -> "bodies[1].volume"; from the command line (no path) just "volume"
std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }

void report(const ProgressFn& progress, const char* stage, double fraction) {
  if (progress) progress(stage, fraction);
}

}  // namespace

std::string OrganRecipe::describe() const {
  std::ostringstream s;
  const OrganSource& o = source;
  s << (o.kind == OrganSource::kVolume ? "volume" : "mesh") << " file=" << std::filesystem::path(o.file).filename().string();
  if (!o.series.empty()) s << " series=" << o.series;
  if (o.allow_gaps) s << " allow_gaps=true";
  if (o.label) s << " label=" << *o.label;
  if (o.window) {
    s << " window=[" << num(o.window->lo) << "," << num(o.window->hi) << "] component="
      << (o.window->component == WindowSelection::kAll ? "all" : o.window->component == WindowSelection::kLargest ? "largest" : "seed");
    if (o.window->component == WindowSelection::kSeed)
      s << " seed=[" << num(o.window->seed.x()) << "," << num(o.window->seed.y()) << "," << num(o.window->seed.z()) << "]";
  }
  if (o.opening || o.closing) s << " opening=" << o.opening << " closing=" << o.closing;
  if (o.crop)
    s << " crop=[" << num(o.crop->lo.x()) << "," << num(o.crop->lo.y()) << "," << num(o.crop->lo.z()) << "," << num(o.crop->hi.x()) << ","
      << num(o.crop->hi.y()) << "," << num(o.crop->hi.z()) << "]";
  if (o.kind == OrganSource::kMesh) s << " scale=" << num(o.mesh_scale) << " voxel=" << num(o.voxel);
  s << (particles ? " particles=" + std::to_string(particles) : " spacing=" + num(spacing));
  s << " near_surface=" << (near_surface ? "true" : "false") << " smoothing=" << smoothing << " blur_voxels=" << num(blur_voxels) << " triangles=" << triangles
    << " skin_support=" << num(skin_support);
  if (lattice_anchor) s << " lattice_anchor=[" << num(lattice_anchor->x()) << "," << num(lattice_anchor->y()) << "," << num(lattice_anchor->z()) << "]";
  return s.str();
}

Expected<std::string> source_digest(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  std::vector<fs::path> files;
  if (fs::is_directory(path, ec)) {
    for (const auto& e : fs::directory_iterator(path, ec))
      if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
  } else if (fs::is_regular_file(path, ec)) {
    files.push_back(path);
  } else {
    return bad_input(path, "", "no such file or folder");
  }
  Fnv1a h;
  std::vector<char> buffer(1 << 16);
  for (const fs::path& f : files) {
    h.mix(f.filename().string());
    std::ifstream in(f, std::ios::binary);
    if (!in) return bad_input(f.string(), "", "cannot be read");
    while (in) {
      in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      h.mix(buffer.data(), static_cast<std::size_t>(in.gcount()));
    }
  }
  std::ostringstream s;
  s << std::hex << h.value;
  return s.str();
}

Expected<PreparedOrgan> prepare_organ(const OrganRecipe& r, const std::string& scene_file, const std::string& json_path,
                                      const ProgressFn& progress, std::uint64_t max_particles) {
  const OrganSource& o = r.source;
  const std::string at = join(json_path, o.kind == OrganSource::kVolume ? "volume" : "mesh");
  PreparedOrgan out;
  out.recipe = r.describe();
  auto digest = source_digest(o.file);
  if (!digest) return bad_input(scene_file, at + ".file", digest.error().what());
  out.source_digest = *digest;

  // the organ as a voxel mask
  report(progress, "reading", 0.0);
  Volume volume;
  std::optional<TriangleMesh> mesh;
  if (o.kind == OrganSource::kVolume) {
    auto v = read_volume(o.file, o.series, o.allow_gaps);
    if (!v) return bad_input(scene_file, at + ".file", v.error().what());
    volume = std::move(*v);
    out.notes = volume.notes;
  } else {
    auto m = read_closed_mesh(o.file, o.mesh_scale);
    if (!m) return bad_input(scene_file, at + ".file", m.error().what());
    mesh = std::move(*m);
    // the voxel edge follows the particle spacing (known only as a count: from the mesh's volume)
    const double spacing = r.particles ? std::cbrt(mesh->enclosed_volume() / static_cast<double>(r.particles)) : r.spacing;
    const double voxel = o.voxel > 0 ? o.voxel : spacing / 4;
    Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
    for (const Vec3& p : mesh->vertices) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const Vec3 cells = (hi - lo) / voxel;
    if (cells.prod() > 5e8)
      return bad_input(scene_file, at + ".voxel", "voxelising at " + num(voxel) + " m makes " + num(cells.prod()) + " voxels (over 5e8); give a coarser voxel");
    report(progress, "voxelising", 0.15);
    volume = voxelize(*mesh, voxel);
    volume.file = o.file;
  }
  report(progress, "selecting", 0.25);
  Expected<OrganMask> mask = o.window ? select_window(volume, *o.window, scene_file, at)
                                      : select_label(volume, o.kind == OrganSource::kMesh ? 1 : o.label.value_or(1), scene_file, at + ".label");
  if (!mask) return mask.error();
  if (o.opening || o.closing)
    if (Status s = clean_mask(*mask, o.opening, o.closing, scene_file, at); !s) return s.error();
  if (o.crop) {
    const Volume& v = *mask->volume;
    for (std::int64_t k = 0; k < v.dims[2]; ++k)
      for (std::int64_t j = 0; j < v.dims[1]; ++j)
        for (std::int64_t i = 0; i < v.dims[0]; ++i) {
          const std::int64_t n = v.index(i, j, k);
          if (!mask->inside[static_cast<std::size_t>(n)]) continue;
          const Vec3 p = v.position(static_cast<double>(i), static_cast<double>(j), static_cast<double>(k));
          if ((p.array() < o.crop->lo.array()).any() || (p.array() > o.crop->hi.array()).any()) mask->inside[static_cast<std::size_t>(n)] = 0;
        }
    update_mask_measures(*mask);
    if (mask->voxels == 0) return bad_input(scene_file, at + ".crop", "the crop box holds none of the organ's voxels");
  }
  out.organ_voxels = mask->voxels;
  out.organ_volume = mask->volume_m3;

  // particles
  out.spacing = r.particles ? std::cbrt(out.organ_volume / static_cast<double>(r.particles)) : r.spacing;
  const double expected = out.organ_volume / std::pow(out.spacing, 3) * (r.near_surface ? 8.0 : 1.0);
  const Vec3 box = (mask->hi - mask->lo) / out.spacing;
  if (expected > static_cast<double>(max_particles) || box.prod() > 4e9)
    return bad_input(scene_file, join(json_path, r.particles ? "particles" : "spacing"),
                     "the spacing " + num(out.spacing) + " m would make about " + num(std::round(expected)) +
                         " particles, over the limit of " + std::to_string(max_particles) + "; give a coarser spacing");
  report(progress, "sampling", 0.35);
  MaskSample sample = sample_mask(*mask, out.spacing, r.near_surface, r.lattice_anchor);
  if (sample.points.empty())
    return bad_input(scene_file, join(json_path, r.particles ? "particles" : "spacing"),
                     "sampled no particles: the spacing " + num(out.spacing) + " m is coarser than the organ");
  out.points = std::move(sample.points);
  out.volumes = std::move(sample.volumes);

  // display surface
  report(progress, "surface", 0.55);
  if (mesh) {
    out.surface = std::move(*mesh);
  } else {
    out.surface = extract_surface(*mask, r.blur_voxels);
    report(progress, "smoothing", 0.65);
    taubin_smooth(out.surface, r.smoothing);
  }
  if (r.triangles > 0 && static_cast<long long>(out.surface.triangles.size()) > r.triangles) {
    report(progress, "decimating", 0.75);
    out.surface = decimate(out.surface, r.triangles);
  }
  // skin weights (eq. 12)
  report(progress, "skin weights", 0.9);
  out.skin_h = r.skin_support * out.spacing;
  out.skin = compute_skin_weights(out.surface.vertices, out.points, Kernel{KernelKind::kSpiky, out.skin_h});
  report(progress, "done", 1.0);
  return out;
}

}  // namespace lapsph
