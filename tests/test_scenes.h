// Small scenes shared by the tests, as text (tests edit them to make bad input).
#pragma once

#include <array>
#include <sstream>
#include <string>

#include "lapsph/app/scene_json.h"
#include "lapsph/build/build_model.h"

namespace lapsph::test {

// One free box of 10 x 4 x 4 particles (spacing 1 cm), a fixed end, a load, a probe.
inline const std::string kBeamScene = R"({
  // comments are allowed
  "format": "lapsph-scene",
  "version": 1,
  "name": "beam",
  "simulation": {"duration": 0.01, "haptic_rate": 1000, "max_substep": 0.00025, "gravity": [0, 0, -9.81]},
  "materials": {"soft": {"model": "hookean", "youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000}},
  "bodies": [
    {"name": "beam", "material": "soft", "spacing": 0.01,
     "shape": {"type": "box", "center": [0, 0, 0], "size": [0.1, 0.04, 0.04]}}
  ],
  "fixed": [{"body": "beam", "region": {"type": "box", "center": [-0.045, 0, 0], "size": [0.011, 0.1, 0.1]}}],
  "loads": [{"body": "beam", "region": {"type": "sphere", "center": [0.045, 0, 0], "radius": 0.03},
             "force": [0, 0, -1], "ramp": 0.005}],
  "probes": [{"name": "tip", "body": "beam", "point": [0.045, 0.005, 0.005]}],
  /* block comments too */
  "outputs": {"frame_rate": 200, "probes_csv": true, "particles_vtk": true}
})";

// A probe through a trocar pressing a small clamped pad 2 mm deep by 0.06 s, then sweeping across it
// (yaw): cheap enough for the sanitizer run.
inline const std::string kPressScene = R"({"format": "lapsph-scene", "version": 1, "name": "press",
    "simulation": {"duration": 0.15, "haptic_rate": 1000, "gravity": [0, 0, -9.81]},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 5000, "poisson_ratio": 0.4, "density": 1000}},
    "bodies": [{"name": "pad", "material": "tissue", "spacing": 0.003,
                "shape": {"type": "box", "center": [0, 0, -0.006], "size": [0.036, 0.018, 0.012]}}],
    "fixed": [{"body": "pad", "region": {"type": "box", "center": [0, 0, -0.011], "size": [1, 1, 0.002]}}],
    "instruments": [{"name": "probe", "parts": [{"sphere": {"radius": 0.005}}], "spacing": 0.001,
                     "trocar": [0, 0, 0.1], "direction": [0, 0, -1],
                     "keyframes": [{"time": 0, "insertion": 0.093}, {"time": 0.06, "insertion": 0.097, "yaw": 0.05},
                                   {"time": 0.15, "insertion": 0.097, "yaw": -0.05}]}],
    "outputs": {"probes_csv": false, "particles_vtk": false, "surfaces_vtk": false}
  })";

// Replaces the first occurrence of `from` (which must be present) by `to`.
inline std::string edit(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos) return "EDIT-FAILED: '" + from + "' not in scene";
  return text.replace(at, from.size(), to);
}

// A closed axis-aligned box as OBJ text (mesh units, normally mm) from corner lo to corner hi,
// two outward triangles a face.
inline std::string box_obj_text(const std::array<double, 3>& lo, const std::array<double, 3>& hi) {
  std::ostringstream s;
  for (int c = 0; c < 8; ++c) s << "v " << (c & 1 ? hi[0] : lo[0]) << " " << (c & 2 ? hi[1] : lo[1]) << " " << (c & 4 ? hi[2] : lo[2]) << "\n";
  const int quads[6][4] = {{1, 3, 4, 2}, {5, 6, 8, 7}, {1, 2, 6, 5}, {3, 7, 8, 4}, {1, 5, 7, 3}, {2, 4, 8, 6}};
  for (const auto& q : quads) s << "f " << q[0] << " " << q[1] << " " << q[2] << "\nf " << q[0] << " " << q[2] << " " << q[3] << "\n";
  return s.str();
}

}  // namespace lapsph::test
