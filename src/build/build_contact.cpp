// Scene -> Model for contact: instruments (src/build/instrument.cpp), the environment meshes, the
// particles on each body's surface.
#include "build_contact.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "lapsph/build/instrument.h"
#include "lapsph/organ/mesh.h"

namespace lapsph {
namespace {

std::string num(double v) { return format_number(v, 3); }

// A particle is on its body's surface when it has fewer than 90 % of the most neighbours any
// particle of the body has (a full SPH neighbourhood means the interior).
void mark_surface(Model& m) {
  const std::int32_t n = m.particle_count();
  m.contact.surface.assign(static_cast<std::size_t>(n), 1);
  if (!m.elastic.enabled) return;
  for (const BodyModel& b : m.bodies) {
    std::int32_t most = 0;
    for (std::int32_t i = b.first; i < b.first + b.count; ++i)
      most = std::max(most, m.elastic.neighbor_begin[i + 1] - m.elastic.neighbor_begin[i]);
    for (std::int32_t i = b.first; i < b.first + b.count; ++i)
      m.contact.surface[i] = (m.elastic.neighbor_begin[i + 1] - m.elastic.neighbor_begin[i]) < 0.9 * most;
  }
}

}  // namespace

Status build_contact(const SceneDesc& scene, Model& m, RunConfig& cfg) {
  if (scene.contact.organ_stiffness == ContactDesc::kTissue && !m.elastic.enabled)
    return bad_input(scene.file, "contact.organ_stiffness",
                     "\"tissue\" takes each body's contact stiffness from its elastic law, and elasticity.enabled is false: "
                     "give a stiffness in N/m, or \"rigid\"");
  for (const InstrumentDesc& d : scene.instruments) {
    Expected<InstrumentModel> tool = build_instrument(scene.file, d);
    if (!tool) return tool.error();
    // the port must lie outside every organ
    for (const BodyModel& b : m.bodies) {
      double best = std::numeric_limits<double>::infinity();
      for (std::int32_t i = b.first; i < b.first + b.count; ++i) best = std::min(best, (m.rest_position[i] - d.trocar).norm());
      if (best < b.spacing)
        return bad_input(scene.file, d.json_path + ".trocar",
                         "expected a port outside the organs, found (" + num(d.trocar.x()) + ", " + num(d.trocar.y()) + ", " +
                             num(d.trocar.z()) + ") inside body \"" + b.name + "\" (" + num(best) + " m from its nearest particle)");
    }
    m.instruments.push_back(std::move(*tool));
  }
  for (const EnvironmentDesc& d : scene.environment) {
    Expected<TriangleMesh> mesh = read_mesh(d.file, d.scale);
    if (!mesh) return bad_input(scene.file, d.json_path + ".mesh", mesh.error().what());
    m.environment.push_back({d.name, std::move(*mesh)});
  }
  if (!cfg.haptics.replay.empty() && m.instruments.empty())
    return bad_input(scene.file, "haptics.replay", "the scene has no instruments for a recording to drive");

  ContactModel& c = m.contact;
  int movable = 0;
  for (const BodyModel& b : m.bodies) {
    bool all_clamped = true;
    for (std::int32_t i = b.first; i < b.first + b.count && all_clamped; ++i) all_clamped = m.clamped[i] != 0;
    movable += all_clamped ? 0 : 1;
  }
  c.organ_organ = scene.contact.enabled && m.bodies.size() >= 2 && movable > 0;
  c.enabled = scene.contact.enabled && (c.organ_organ || (!m.instruments.empty() && movable > 0));
  c.organ_friction = scene.contact.organ_friction;
  c.depenetration_speed = scene.contact.depenetration_speed;
  c.organ_compliance.assign(m.bodies.size(), 0.0);
  for (std::size_t b = 0; b < m.bodies.size(); ++b) {
    if (scene.contact.organ_stiffness > 0.0) {
      c.organ_compliance[b] = 0.5 / scene.contact.organ_stiffness;  // two in series: the pair's stiffness as given
    } else if (scene.contact.organ_stiffness == ContactDesc::kTissue && m.elastic.enabled) {
      const MaterialLaw& law = m.elastic.laws[static_cast<std::size_t>(m.elastic.material_of_body[b])];
      const double G = law.rest_shear_modulus(), K = law.rest_bulk_modulus();
      const double E = 9.0 * K * G / (3.0 * K + G);  // rest Young's modulus
      c.organ_compliance[b] = 1.0 / (E * m.bodies[b].spacing);
    }
  }
  c.pressure_mask = scene.contact.pressure_mask;
  c.environment_stiffness = scene.haptics.environment_stiffness;
  c.radius.clear();
  double spacing_max = 0.0, tool_spacing = 0.0;
  for (const BodyModel& b : m.bodies) c.radius.push_back(0.5 * b.spacing), spacing_max = std::max(spacing_max, b.spacing);
  for (const InstrumentModel& t : m.instruments) tool_spacing = std::max(tool_spacing, t.spacing);
  c.cell = std::max(spacing_max, 0.5 * spacing_max + tool_spacing);
  if (!c.enabled) return Ok{};
  mark_surface(m);
  return Ok{};
}

}  // namespace lapsph
