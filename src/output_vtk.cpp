// VTK XML output for ParaView: one UnstructuredGrid (.vtu) per frame with every particle as a
// VTK_VERTEX cell, and a .pvd collection that gives each frame its simulated time.
#include <cstdio>
#include <filesystem>

#include "lapsph/output.h"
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

Status VtkSeriesWriter::on_frame(const Model& model, const State& state) {
  char name[64];
  std::snprintf(name, sizeof name, "%s_%06lld.vtu", stem_.c_str(), static_cast<long long>(files_.size()));
  if (Status st = write_vtu((std::filesystem::path(dir_) / name).string(), model, state); !st) return st;
  files_.push_back(name);
  times_.push_back(state_time(model, state));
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
