// Scene -> Model for contact: instruments (src/instrument.cpp), the environment meshes, the
// particles on each body's surface, and the pressure-mask weights of eq. 11.
#include "build_contact.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "lapsph/mesh.h"

namespace lapsph {
namespace {

std::string num(double v) {
  std::ostringstream o;
  o.precision(3);
  o << v;
  return o.str();
}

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

// eq. 11: f_j = W(x_i - x_j, h) / sum_j W(x_i - x_j, h) f, over i and its rest neighbours, with the
// body's SPH kernel (the paper reuses it as the mask).
void build_mask(Model& m) {
  ContactModel& c = m.contact;
  const std::int32_t n = m.particle_count();
  c.mask_begin.assign(1, 0);
  c.mask_particle.clear();
  c.mask_weight.clear();
  for (std::int32_t i = 0; i < n; ++i) {
    const std::size_t row = c.mask_particle.size();
    if (m.elastic.enabled && c.pressure_mask) {
      const Kernel& k = m.elastic.kernel[static_cast<std::size_t>(m.body_of[i])];
      c.mask_particle.push_back(i);
      c.mask_weight.push_back(k.value(0.0));
      for (std::int32_t e = m.elastic.neighbor_begin[i]; e < m.elastic.neighbor_begin[i + 1]; ++e) {
        const std::int32_t j = m.elastic.neighbor[e];
        c.mask_particle.push_back(j);
        c.mask_weight.push_back(k.value((m.rest_position[i] - m.rest_position[j]).norm()));
      }
    } else {
      c.mask_particle.push_back(i);
      c.mask_weight.push_back(1.0);
    }
    double sum = 0.0;
    for (std::size_t e = row; e < c.mask_weight.size(); ++e) sum += c.mask_weight[e];
    for (std::size_t e = row; e < c.mask_weight.size(); ++e) c.mask_weight[e] /= sum;
    c.mask_begin.push_back(static_cast<std::int32_t>(c.mask_particle.size()));
  }
}

}  // namespace

Status build_contact(const SceneDesc& scene, Model& m) {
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
  m.haptics = scene.haptics;
  if (!m.haptics.replay.empty() && m.instruments.empty())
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
  c.pressure_mask = scene.contact.pressure_mask;
  c.radius.clear();
  double spacing_max = 0.0, tool_spacing = 0.0;
  for (const BodyModel& b : m.bodies) c.radius.push_back(0.5 * b.spacing), spacing_max = std::max(spacing_max, b.spacing);
  for (const InstrumentModel& t : m.instruments) tool_spacing = std::max(tool_spacing, t.spacing);
  c.cell = std::max(spacing_max, 0.5 * spacing_max + tool_spacing);
  if (!c.enabled) return Ok{};
  mark_surface(m);
  build_mask(m);
  return Ok{};
}

}  // namespace lapsph
