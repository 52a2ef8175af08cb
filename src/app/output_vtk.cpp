// VTK XML output for ParaView: per frame, one UnstructuredGrid (.vtu) with every particle as a
// VTK_VERTEX cell, or one PolyData (.vtp) with the organs' skinned surfaces; and a .pvd collection
// that gives each frame its simulated time.
#include <cstdio>
#include <filesystem>

#include "lapsph/app/output.h"
#include "lapsph/engine/skinning.h"
#include "output_files.h"

namespace lapsph {

Status write_vtu(const std::string& path, const Model& model, const State& state) {
  const std::int64_t n = model.particle_count();
  std::string s;
  s.reserve(static_cast<std::size_t>(n) * 160 + 1024);
  s += "<?xml version=\"1.0\"?>\n";
  s += "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n";
  s += "<UnstructuredGrid>\n";
  s += "<Piece NumberOfPoints=\"" + std::to_string(n) + "\" NumberOfCells=\"" + std::to_string(n) + "\">\n";
  auto vectors = [&](const char* name, auto value) {
    s += std::string("<DataArray type=\"Float64\" Name=\"") + name + "\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (std::int64_t i = 0; i < n; ++i) {
      const Vec3 v = value(i);
      append_number(s, v.x()), s += ' ', append_number(s, v.y()), s += ' ', append_number(s, v.z()), s += '\n';
    }
    s += "</DataArray>\n";
  };
  s += "<Points>\n";
  vectors("position", [&](std::int64_t i) { return state.position[i]; });
  s += "</Points>\n";
  s += "<PointData Vectors=\"displacement\" Scalars=\"body\">\n";
  vectors("displacement", [&](std::int64_t i) { return Vec3(state.position[i] - model.rest_position[i]); });
  vectors("velocity", [&](std::int64_t i) { return state.velocity[i]; });
  s += "<DataArray type=\"Int32\" Name=\"body\" format=\"ascii\">\n";
  for (std::int64_t i = 0; i < n; ++i) s += std::to_string(model.body_of[i]) + '\n';
  s += "</DataArray>\n<DataArray type=\"UInt8\" Name=\"clamped\" format=\"ascii\">\n";
  for (std::int64_t i = 0; i < n; ++i) s += model.clamped[i] ? "1\n" : "0\n";
  s += "</DataArray>\n</PointData>\n";
  s += "<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  for (std::int64_t i = 0; i < n; ++i) s += std::to_string(i) + '\n';
  s += "</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  for (std::int64_t i = 0; i < n; ++i) s += std::to_string(i + 1) + '\n';
  s += "</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n";
  for (std::int64_t i = 0; i < n; ++i) s += "1\n";  // VTK_VERTEX
  s += "</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";
  return write_file_atomically(path, s);
}

Status write_surfaces_vtp(const std::string& path, const BuiltScene& scene, const State& state) {
  const Model& model = scene.model;
  const RunConfig& config = scene.config;
  // every organ's display surface, skinned to its particles as the frames are (render.skinning_order:
  // 1 with each particle's F, 0 by eq. 12, u_v = sum_j w_vj u_j)
  std::vector<Vec3> points, displacement, skinned, rest, moved, scratch;
  std::vector<Mat3> deformation;
  std::vector<std::array<std::int64_t, 3>> triangles;
  std::vector<std::int32_t> body_of_triangle;
  for (std::size_t b = 0; b < model.bodies.size(); ++b) {
    const BodyModel& body = model.bodies[b];
    const BodyInfo& info = config.bodies[b];
    if (info.surface.triangles.empty()) continue;
    rest.assign(model.rest_position.begin() + body.first, model.rest_position.begin() + body.first + body.count);
    moved.assign(state.position.begin() + body.first, state.position.begin() + body.first + body.count);
    if (config.render.skinning_order == 1) skinning_deformation(model, static_cast<std::int32_t>(b), state.position, scratch, deformation);
    else deformation.clear();
    skin_vertices(info.skin, info.surface.vertices, rest, moved, deformation, skinned);
    const auto offset = static_cast<std::int64_t>(points.size());
    for (std::size_t v = 0; v < skinned.size(); ++v) points.push_back(skinned[v]), displacement.push_back(skinned[v] - info.surface.vertices[v]);
    for (const auto& t : info.surface.triangles) {
      triangles.push_back({offset + t[0], offset + t[1], offset + t[2]});
      body_of_triangle.push_back(static_cast<std::int32_t>(b));
    }
  }
  std::string s;
  s.reserve(points.size() * 120 + triangles.size() * 40 + 1024);
  s += "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PolyData>\n";
  s += "<Piece NumberOfPoints=\"" + std::to_string(points.size()) + "\" NumberOfPolys=\"" + std::to_string(triangles.size()) + "\">\n";
  auto vectors = [&](const char* name, const std::vector<Vec3>& v) {
    s += std::string("<DataArray type=\"Float64\" Name=\"") + name + "\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (const Vec3& x : v) append_number(s, x.x()), s += ' ', append_number(s, x.y()), s += ' ', append_number(s, x.z()), s += '\n';
    s += "</DataArray>\n";
  };
  s += "<Points>\n";
  vectors("position", points);
  s += "</Points>\n<PointData Vectors=\"displacement\">\n";
  vectors("displacement", displacement);
  s += "</PointData>\n<CellData Scalars=\"body\">\n<DataArray type=\"Int32\" Name=\"body\" format=\"ascii\">\n";
  for (std::int32_t b : body_of_triangle) s += std::to_string(b) + '\n';
  s += "</DataArray>\n</CellData>\n<Polys>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  for (const auto& t : triangles) s += std::to_string(t[0]) + ' ' + std::to_string(t[1]) + ' ' + std::to_string(t[2]) + '\n';
  s += "</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  for (std::size_t t = 0; t < triangles.size(); ++t) s += std::to_string(3 * (t + 1)) + '\n';
  s += "</DataArray>\n</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n";
  return write_file_atomically(path, s);
}

Status VtkSeriesWriter::on_frame(const BuiltScene& scene, const State& state, const TickFindings&) {
  char name[64];
  std::snprintf(name, sizeof name, "%s_%06lld.%s", stem_.c_str(), static_cast<long long>(files_.size()), surfaces_ ? "vtp" : "vtu");
  const std::string path = (std::filesystem::path(dir_) / name).string();
  if (Status st = surfaces_ ? write_surfaces_vtp(path, scene, state) : write_vtu(path, scene.model, state); !st) return st;
  files_.push_back(name);
  times_.push_back(state_time(scene.model, state));
  return Ok{};
}

Status VtkSeriesWriter::finish() {
  std::string s = "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n";
  for (std::size_t k = 0; k < files_.size(); ++k) {
    s += "<DataSet timestep=\"";
    append_number(s, times_[k]);
    s += "\" group=\"\" part=\"0\" file=\"" + files_[k] + "\"/>\n";
  }
  s += "</Collection>\n</VTKFile>\n";
  return write_file_atomically((std::filesystem::path(dir_) / (stem_ + ".pvd")).string(), s);
}

}  // namespace lapsph
