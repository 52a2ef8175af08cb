// Scene description -> Model: estimate memory, sample bodies, select regions, find probes, plan stages.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include "lapsph/build/build_model.h"

#include "build_contact.h"
#include "lapsph/build/sampling.h"
#include "lapsph/engine/elastic.h"
#include "lapsph/engine/kernels.h"
#include "lapsph/engine/scratch.h"
#include "lapsph/organ/prepare.h"
#include "lapsph/organ/surface.h"

namespace lapsph {
namespace {

std::string bytes_text(double b) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
  int u = 0;
  while (b >= 1024.0 && u < 6) b /= 1024.0, ++u;
  std::ostringstream s;
  s.precision(3);
  s << b << " " << units[u];
  return s.str();
}

std::string num(double v) { return format_number(v, 4); }

std::uint64_t memory_budget(const BuildLimits& limits) {
  if (limits.memory_budget_bytes) return limits.memory_budget_bytes;
  const std::uint64_t available = available_memory_bytes();
  return available ? available / 5 * 4 : (std::uint64_t{4} << 30);
}

// What each body will be sampled from, resolved before any particle exists.
struct BodySource {
  double spacing = 0.0;            // m
  double volume = 0.0;             // m^3, of the shape or the selected voxels
  double lattice_points = 0.0;     // points the sampler visits
  std::optional<PreparedOrgan> organ;  // organ bodies (prepared, or read from a model file)
};

// Refuses a scene whose particles would not fit, before any are allocated.
Status check_memory(const SceneDesc& scene, const std::vector<BodySource>& sources, const BuildLimits& limits) {
  double total = 0.0, worst = -1.0;
  std::size_t worst_body = 0;
  for (std::size_t b = 0; b < scene.bodies.size(); ++b) {
    const BodyDesc& d = scene.bodies[b];
    const double dx = sources[b].spacing;
    const double expected = sources[b].volume / (dx * dx * dx);
    total += expected;
    if (expected > worst) worst = expected, worst_body = b;
    // the sampler visits every lattice point of the bounding box: bound that work too
    if (sources[b].lattice_points > 4e9)
      return bad_input(scene.file, d.json_path + ".spacing",
                       "spacing " + num(dx) + " m is too fine for this body: its lattice has " + num(sources[b].lattice_points) +
                           " points (limit 4e9)");
  }
  const double need = total * static_cast<double>(bytes_per_particle(scene.elasticity));
  const double budget = static_cast<double>(memory_budget(limits));
  const BodyDesc& d = scene.bodies[worst_body];
  if (total > static_cast<double>(std::numeric_limits<std::int32_t>::max()) || need > budget)
    return bad_input(scene.file, d.json_path + (d.particles ? ".particles" : ".spacing"),
                     "spacing " + num(sources[worst_body].spacing) + " m would make about " + num(total) +
                         " particles in all, needing about " + bytes_text(need) + ", but only " + bytes_text(budget) +
                         " may be used (80 % of available memory); choose a larger spacing");
  return Ok{};
}

// Prepares each organ body (through the cache) or reads its model file, and fixes every body's
// spacing. Organs are prepared under a particle limit from the memory budget, so an absurd spacing
// is refused before it is sampled.
Status resolve_sources(const SceneDesc& scene, const BuildLimits& limits, std::vector<BodySource>& out) {
  const auto max_particles = static_cast<std::uint64_t>(static_cast<double>(memory_budget(limits)) /
                                                        static_cast<double>(bytes_per_particle(scene.elasticity)));
  for (const BodyDesc& d : scene.bodies) {
    BodySource src;
    if (d.organ || !d.model_file.empty()) {
      Expected<PreparedOrgan> organ = d.organ ? prepare_cached(*d.organ, limits.cache_dir, scene.file, d.json_path,
                                                               limits.progress ? [&](const std::string& stage, double f) { limits.progress(d.name, stage, f); }
                                                                               : ProgressFn{},
                                                               nullptr, max_particles)
                                              : read_prepared(d.model_file);
      if (!organ) return d.organ ? organ.error() : bad_input(scene.file, d.json_path + ".model", organ.error().what());
      src.volume = organ->organ_volume;
      src.spacing = organ->spacing;
      src.lattice_points = static_cast<double>(organ->points.size());
      src.organ = std::move(organ.value());
    } else {
      src.spacing = d.spacing;
      src.volume = d.shape.volume();
      src.lattice_points = lattice_count_bound(d.shape, d.spacing);
    }
    out.push_back(std::move(src));
  }
  return Ok{};
}

std::vector<std::int32_t> select_region(const Model& m, const RegionSelection& r, int body) {
  std::vector<std::int32_t> out;
  for (std::int32_t i = 0; i < m.particle_count(); ++i)
    if ((body < 0 || m.body_of[i] == body) && r.region.contains(m.rest_position[i])) out.push_back(i);
  return out;
}

int body_index(const Model& m, const std::string& name) {
  for (std::size_t b = 0; b < m.bodies.size(); ++b)
    if (m.bodies[b].name == name) return static_cast<int>(b);
  return -1;
}

Status select_or_fail(const SceneDesc& scene, const Model& m, const RegionSelection& r,
                      std::vector<std::int32_t>& out) {
  out = select_region(m, r, r.body.empty() ? -1 : body_index(m, r.body));
  if (out.empty())
    return bad_input(scene.file, r.json_path + ".region",
                     "the " + r.region.describe() + " at (" + num(r.region.center.x()) + ", " + num(r.region.center.y()) +
                         ", " + num(r.region.center.z()) + ") selects no particles: it lies outside " +
                         (r.body.empty() ? std::string("every body") : "body \"" + r.body + "\""));
  return Ok{};
}

// what the frames draw of the organs' surfaces, for the renderer's stage line
std::string drawn_triangles(const RenderDesc& r, const RunConfig& cfg) {
  std::size_t drawn = 0, prepared = 0;
  for (const BodyInfo& b : cfg.bodies) drawn += b.drawn_surface().triangles.size(), prepared += b.surface.triangles.size();
  if (prepared == 0) return "";
  const std::string why = r.triangles == RenderDesc::kAutoTriangles
                              ? "render.triangles auto, one per " + std::to_string(RenderDesc::kPixelsPerTriangle) + " pixels"
                              : "render.triangles " + std::to_string(r.triangles);
  if (drawn == prepared) return ", " + std::to_string(drawn) + " organ triangles";
  return ", " + std::to_string(drawn) + " organ triangles (the display surfaces' " + std::to_string(prepared) + ", decimated: " + why + ")";
}

// The engine's stages under the names the step times them by (stage_name), then the outputs.
void plan_stages(const SceneDesc& scene, const Model& m, RunConfig& cfg) {
  auto add = [&](std::string name, bool built, std::string reason) { cfg.stages.push_back({std::move(name), built, std::move(reason)}); };
  const bool gravity = m.gravity.squaredNorm() > 0.0;
  add(stage_name(StageId::kExternalForces), gravity || !m.loads.empty(),
      gravity || !m.loads.empty() ? std::string(gravity ? (m.gravity_ramp > 0.0 ? "gravity (ramped in over " + num(m.gravity_ramp) + " s)" : "gravity") : "") + (gravity && !m.loads.empty() ? " + " : "") +
                                        (m.loads.empty() ? "" : std::to_string(m.loads.size()) + " distributed load(s)")
                                  : "no gravity and no loads");
  const ElasticityDesc& el = scene.elasticity;
  if (!el.enabled) {
    add(stage_name(StageId::kElasticity), false, "elasticity.enabled is false: particles move freely under gravity and loads");
  } else {
    std::ostringstream r;
    r << "total-Lagrangian SPH, " << kernel_name(el.kernel) << " kernel, h = " << el.support << " spacings, "
      << m.elastic.neighbor.size() << " neighbour pairs, " << (!el.correction ? "uncorrected" : el.correction_order == 2 ? "quadratic correction" : "Bonet-Lok corrected")
      << (el.second_order_quadrature ? ", second-order quadrature" : "")
      << ", " << (el.strain == StrainMeasure::kGreen ? "Green strain" : "the paper's strain as printed")
      << (el.xsph > 0 ? ", XSPH" : "") << (el.damping > 0 ? ", damped" : "");
    const bool organ_law = std::any_of(m.elastic.laws.begin(), m.elastic.laws.end(), [](const MaterialLaw& law) {
      return law.model == MaterialModel::kOrganPaper || law.model == MaterialModel::kOrganHyperelastic;
    });
    if (organ_law)
      r << (el.stiffening_cap > 0 ? ", the organ laws' stiffening capped at " + num(el.stiffening_cap) + "x" : ", no stiffening cap on the organ laws");
    r << "; stable step at rest "
      << cfg.rest_stable_dt << " s";
    add(stage_name(StageId::kElasticity), true, r.str());
  }
  add(stage_name(StageId::kHourglass), el.enabled && el.hourglass > 0.0,
      el.enabled && el.hourglass > 0.0 ? "Ganzenmueller penalty" : "elasticity.hourglass is 0");
  const IntegratorKind integrator = scene.simulation.integrator;
  add(stage_name(StageId::kIntegrate), true, integrator == IntegratorKind::kVelocityVerlet ? "velocity Verlet"
                         : integrator == IntegratorKind::kRK2                           ? "RK2 (midpoint)"
                         : integrator == IntegratorKind::kSplit ? "split: symplectic Euler for the elastic force less its volumetric part"
                                                                : "symplectic Euler");
  const bool split = integrator == IntegratorKind::kSplit && el.enabled;
  add(stage_name(StageId::kVolumeSolve), split,
      split ? "linearly implicit volumetric pressure, Jacobi-preconditioned CG to a relative residual of " +
                  num(m.implicit_tolerance) + " (at most " + std::to_string(m.implicit_max_iterations) + " iterations)"
            : "simulation.integrator is not \"split\"");
  add(stage_name(StageId::kConstraints), !scene.fixed.empty(),
      scene.fixed.empty() ? "no fixed regions" : std::to_string(scene.fixed.size()) + " fixed region(s)");
  // bodies or instruments that can touch need the contact grid
  if (!m.contact.enabled) {
    add(stage_name(StageId::kContact), false, !scene.contact.enabled ? "contact.enabled is false"
                               : m.bodies.size() < 2 && m.instruments.empty() ? "one body and no instrument"
                                                                                : "no body can move");
  } else {
    std::ostringstream r;
    r << "uniform grid, cell " << m.contact.cell << " m; " << m.instruments.size() << " instrument(s)"
      << (m.contact.organ_organ ? ", organ-organ pairs" : "");
    if (m.contact.organ_organ && !m.contact.organ_compliance.empty() && m.contact.organ_compliance[0] > 0.0) {
      r << " (compliant, per particle:";  // a pair's stiffness is its two particles' in series
      for (std::size_t b = 0; b < m.bodies.size(); ++b)
        r << (b ? ", " : " ") << num(1.0 / m.contact.organ_compliance[b]) << " N/m " << m.bodies[b].name;
      r << ")";
    }
    r << ", impulses with Coulomb friction"
      << (m.contact.pressure_mask && m.elastic.enabled ? ", pressure mask (eq. 11)" : "");
    if (!m.instruments.empty())
      r << (std::isfinite(m.contact.depenetration_speed)
                ? ", push-out of instruments at most " + num(m.contact.depenetration_speed) + " m/s past their own motion"
                : ", push-out of instruments unlimited");
    add(stage_name(StageId::kContact), true, r.str());
  }
  if (!m.instruments.empty())
    add(stage_name(StageId::kHaptics), true, "force per instrument every tick, clamped to " + num(cfg.haptics.max_force) + " N, " +
                             (!cfg.haptics.device.empty() ? "live from " + cfg.haptics.device + " (OpenIGTLink), in real time" : cfg.haptics.replay.empty() ? std::string("scripted") : "replayed from " + cfg.haptics.replay) +
                             (m.environment.empty() ? "" : ", Bullet walls"));
  add("renderer", scene.render.enabled,
      scene.render.enabled ? std::to_string(scene.render.width) + "x" + std::to_string(scene.render.height) + ", " +
                                 (scene.render.camera.kind == CameraDesc::kLaparoscope
                                      ? std::to_string(static_cast<int>(scene.render.camera.optic_deg)) + "-degree laparoscope"
                                      : std::string("free camera")) +
                                 (scene.render.png ? ", PNG frames" : "") + (scene.render.video.empty() ? "" : ", video " + scene.render.video) +
                                 drawn_triangles(scene.render, cfg)
                           : "no \"render\" section");
  if (cfg.task) {
    const TaskDesc& t = cfg.task->desc;
    add("task", true, "\"" + t.name + "\": " + std::to_string(t.goals.size()) + " goal(s) " + (t.in_order ? "in order" : "in any order") +
                          ", scored every tick into score.json");
  } else {
    add("task", false, "no \"task\" section");
  }
  add("probe_output", !cfg.probes.empty() && cfg.outputs.probes_csv,
      cfg.probes.empty() ? "no probes" : (cfg.outputs.probes_csv ? "probes.csv every tick" : "outputs.probes_csv is false"));
  const bool any_region_force = !scene.fixed.empty() || !scene.force_probes.empty();
  add("reaction_output", any_region_force && cfg.outputs.reactions_csv,
      !any_region_force ? "no fixed regions or force probes"
      : cfg.outputs.reactions_csv ? "reactions.csv every tick: each fixed region's force on its bodies, each force probe's internal force"
                                  : "outputs.reactions_csv is false");
  add("particle_output", cfg.outputs.particles_vtk, cfg.outputs.particles_vtk ? "VTK series every frame" : "outputs.particles_vtk is false");
  bool any_surface = false;
  for (const BodyInfo& b : cfg.bodies) any_surface |= !b.surface.triangles.empty();
  add("surface_output", cfg.outputs.surfaces_vtk && any_surface,
      !any_surface ? "no body has a display surface (organs have; primitives do not)"
                     : cfg.outputs.surfaces_vtk ? "skinned organ surfaces (eq. 12), VTK series every frame" : "outputs.surfaces_vtk is false");
}


// A traction load (loads[].distribution "traction"): the uniform traction t on the face the region
// selects, shared as the nodal forces that balance the homogeneous state it causes. Under a uniform
// stress P the elastic force is f_i = V_i P v_i with v_i = B_i g_i + sum_j B_j d'_ij (the force
// pass, elasticity.cpp), nonzero only within a support of a surface; with P = t n^T for a face of
// outward normal n, the load f_i = t V_i (n . v_i) / A (sum_i -V_i v_i = A n) makes that state the
// discrete equilibrium. Spread by volume over the face layer instead, the load meets a boundary
// layer whose second row of particles pulls the other way, and the block is not homogeneous. The
// weights cover the selected particles and their neighbours; some are negative.
Status traction_weights(const std::string& file, const std::string& path, const Model& m, LoadModel& load) {
  const ElasticModel& e = m.elastic;
  if (!e.enabled) return bad_input(file, path + ".distribution", "\"traction\" needs elasticity: its shares come from the SPH operator");
  std::vector<std::int32_t> near = load.particles;
  for (const std::int32_t i : load.particles)
    for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) near.push_back(e.neighbor[a]);
  std::sort(near.begin(), near.end());
  near.erase(std::unique(near.begin(), near.end()), near.end());
  const Vec3* force_coefficient = e.vgrad_force.empty() ? e.vgrad.data() : e.vgrad_force.data();
  std::vector<Vec3> v(near.size(), Vec3::Zero());
  Vec3 normal = Vec3::Zero();
  double scale = 0.0;
  for (std::size_t k = 0; k < near.size(); ++k) {
    const std::int32_t i = near[k];
    Vec3 sum = e.correction[i] * e.vgrad_sum[i];
    for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) sum += e.correction[e.neighbor[a]] * force_coefficient[a];
    v[k] = sum;
    normal -= e.volume[i] * sum;
    scale += e.volume[i] * sum.norm();
  }
  if (!(normal.norm() > 1e-3 * scale))
    return bad_input(file, path + ".region", "\"traction\" needs the particles of one face of a body, and the region selects " +
                                                 std::to_string(load.particles.size()) + " whose surface normals cancel (no face, or a whole body)");
  normal.normalize();
  load.particles.clear(), load.weight.clear();
  double total = 0.0;
  for (std::size_t k = 0; k < near.size(); ++k) {
    const double w = -e.volume[near[k]] * normal.dot(v[k]);
    if (std::abs(w) <= 1e-12 * scale) continue;  // the interior: no share
    load.particles.push_back(near[k]), load.weight.push_back(w), total += w;
  }
  for (double& w : load.weight) w /= total;  // total = the face's area
  return Ok{};
}

}  // namespace

std::uint64_t available_memory_bytes() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  std::uint64_t kb = 0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024;
  return 0;
}

Vec3 body_color(const BodyDesc* desc, const std::string& name, std::size_t index) {
  if (desc && desc->color) return *desc->color;
  std::string n = name;
  for (char& c : n) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  // linear RGB, after the look of tissue under a scope light
  if (n.find("liver") != std::string::npos) return Vec3(0.42, 0.09, 0.06);
  if (n.find("kidney") != std::string::npos) return Vec3(0.45, 0.14, 0.12);
  if (n.find("spleen") != std::string::npos) return Vec3(0.30, 0.05, 0.10);
  if (n.find("gall") != std::string::npos) return Vec3(0.20, 0.35, 0.08);
  if (n.find("stomach") != std::string::npos || n.find("bowel") != std::string::npos) return Vec3(0.60, 0.35, 0.30);
  static const Vec3 palette[] = {Vec3(0.55, 0.25, 0.20), Vec3(0.50, 0.40, 0.30), Vec3(0.35, 0.20, 0.30), Vec3(0.60, 0.45, 0.35)};
  return palette[index % 4];
}

bool RunConfig::stage_built(const std::string& name) const {
  for (const Stage& s : stages)
    if (s.name == name) return s.built;
  return false;
}

std::uint64_t bytes_per_particle(const ElasticityDesc& elasticity) {
  // model: X, V, m, 1/m, body, clamped; state: x, v; scratch: f; sampling buffer: X;
  // doubled for vector growth and output buffers
  const std::uint64_t model = 3 * 8 + 8 + 8 + 8 + 4 + 1, state = 2 * 3 * 8, scratch = 3 * 8, sampling = 3 * 8;
  std::uint64_t bytes = 2 * (model + state + scratch + sampling);
  if (elasticity.enabled) {
    // neighbours within the support (4/3 pi s^3 of them), each an index, V grad W and V W, kept twice
    // while building; per particle B, N, F, P B (3x3 doubles), rank, density, modulus, flag
    const double s = elasticity.support;
    const auto neighbours = static_cast<std::uint64_t>(4.0 / 3.0 * 3.14159265 * s * s * s + 1.0);
    bytes += neighbours * (2 * 4 + 3 * 8 + 8) + 4 * 72 + 1 + 8 + 8 + 1 + 2 * 48;
  }
  return bytes;
}

Expected<BuiltScene> build_scene(const SceneDesc& scene, const BuildLimits& limits) {
  std::vector<BodySource> sources;
  if (Status s = resolve_sources(scene, limits, sources); !s) return s.error();
  if (Status s = check_memory(scene, sources, limits); !s) return s.error();

  BuiltScene built;
  Model& m = built.model;
  RunConfig& cfg = built.config;
  cfg.scene_file = scene.file;
  cfg.scene_name = scene.name;
  for (const MaterialDesc& d : scene.materials) cfg.materials.push_back(d.name);
  cfg.outputs = scene.outputs;
  cfg.render = scene.render;
  cfg.haptics = scene.haptics;
  m.gravity = scene.simulation.gravity;
  m.gravity_ramp = scene.simulation.gravity_ramp;
  m.settle_ticks = static_cast<int>(std::lround(scene.simulation.settle * scene.simulation.haptic_rate));
  m.settle_damping = scene.simulation.settle_damping;
  m.integrator = scene.simulation.integrator;
  m.implicit_tolerance = scene.simulation.implicit_tolerance;
  m.implicit_max_iterations = scene.simulation.implicit_max_iterations;

  // time: a tick is 1/haptic_rate; substeps keep the physics dt at or below max_substep
  m.tick_dt = 1.0 / scene.simulation.haptic_rate;
  m.min_substeps_per_tick = scene.simulation.max_substep
                                ? static_cast<int>(std::ceil(m.tick_dt / *scene.simulation.max_substep - 1e-9))
                                : 1;
  m.min_substeps_per_tick = std::max(1, m.min_substeps_per_tick);
  m.max_substep_dt = m.tick_dt / m.min_substeps_per_tick;
  cfg.ticks_total = std::max<std::int64_t>(1, std::llround(scene.simulation.duration * scene.simulation.haptic_rate));
  cfg.ticks_per_frame = std::max<std::int64_t>(1, std::llround(scene.simulation.haptic_rate / scene.outputs.frame_rate));

  // the frames' triangle budget (render.triangles) against the organs' display surfaces
  std::size_t organ_triangles = 0;
  for (const BodySource& src : sources)
    if (src.organ) organ_triangles += src.organ->surface.triangles.size();
  const long long triangle_budget = !scene.render.enabled ? 0
                                    : scene.render.triangles == RenderDesc::kAutoTriangles
                                        ? std::max<long long>(1, static_cast<long long>(scene.render.width) * scene.render.height / RenderDesc::kPixelsPerTriangle)
                                        : scene.render.triangles;
  const bool decimate_drawn = triangle_budget > 0 && static_cast<long long>(organ_triangles) > triangle_budget;

  // bodies: lattice particles with the cell volume dx^3
  for (std::size_t b = 0; b < scene.bodies.size(); ++b) {
    const BodyDesc& d = scene.bodies[b];
    const MaterialDesc& mat = scene.materials[static_cast<std::size_t>(d.material_index)];
    const BodySource& src = sources[b];
    const double dx = src.spacing;
    std::vector<Vec3> points;
    std::vector<double> volumes_of;
    if (src.organ) {
      for (const std::string& note : src.organ->notes) cfg.warnings.push_back(d.json_path + ".volume: " + note);
      points = src.organ->points;
      volumes_of = src.organ->volumes;
    } else {
      points = sample_lattice(d.shape, dx);
      volumes_of.assign(points.size(), dx * dx * dx);
    }
    BodyModel body;
    body.name = d.name;
    body.material = d.material_index;
    body.first = m.particle_count();
    body.count = static_cast<std::int32_t>(points.size());
    body.spacing = dx;
    body.initial_velocity = d.velocity;
    BodyInfo info;
    info.shape_volume = src.volume;
    info.sampled_volume = 0.0;
    for (double v : volumes_of) info.sampled_volume += v;
    info.mass = mat.density * info.sampled_volume;
    info.shape = src.organ ? src.organ->recipe + " (" + std::to_string(src.organ->organ_voxels) + " voxels, " +
                                 num(src.organ->organ_volume * 1e6) + " mL)"
                           : d.shape.describe();
    if (src.organ) {
      info.surface = src.organ->surface;
      info.skin = src.organ->skin;
      // the organ's share of the frame's budget, at least kMinDrawnTriangles (a recognisable
      // shape); skinned from the same particles with the same kernel (eq. 12)
      constexpr long long kMinDrawnTriangles = 100;
      const auto own = static_cast<long long>(info.surface.triangles.size());
      const long long share = std::max(kMinDrawnTriangles, own * triangle_budget / static_cast<long long>(std::max<std::size_t>(1, organ_triangles)));
      if (decimate_drawn && share < own) {
        info.decimated_surface = decimate(info.surface, share);
        info.decimated_skin = compute_skin_weights(info.decimated_surface.vertices, src.organ->points, Kernel{KernelKind::kSpiky, src.organ->skin_h});
      }
    }
    info.color = body_color(&d, d.name, b);
    for (std::size_t k = 0; k < points.size(); ++k) {
      m.rest_position.push_back(points[k]);
      m.volume.push_back(volumes_of[k]);
      m.mass.push_back(mat.density * volumes_of[k]);
      m.inverse_mass.push_back(1.0 / (mat.density * volumes_of[k]));
      m.body_of.push_back(static_cast<std::int32_t>(b));
      m.clamped.push_back(0);
      m.fixed_axes.push_back(0);
    }
    if (body.count == 0)
      return bad_input(scene.file, d.json_path + (d.particles ? ".particles" : ".spacing"),
                       "sampled no particles: the spacing " + num(dx) + " m is coarser than the organ");
    const double rel = (info.sampled_volume - info.shape_volume) / info.shape_volume;
    if (std::abs(rel) > 0.01)
      cfg.warnings.push_back(d.json_path + ": sampled volume " + num(info.sampled_volume) + " m^3 differs from the shape's " +
                             num(info.shape_volume) + " m^3 by " + num(100.0 * rel) +
                           " %; a spacing that divides the shape's dimensions samples it more closely");
    m.bodies.push_back(body);
    cfg.bodies.push_back(std::move(info));
  }

  // fixed regions hold their particles along their axes; held along all three, a particle is
  // clamped: inverse mass 0, at rest
  std::vector<std::int32_t> region_of(static_cast<std::size_t>(m.particle_count()), -1);
  for (const FixedDesc& f : scene.fixed) {
    std::vector<std::int32_t> sel;
    if (Status s = select_or_fail(scene, m, f, sel); !s) return s.error();
    for (std::int32_t i : sel) {
      m.fixed_axes[i] |= f.axes;
      if (region_of[i] < 0) region_of[i] = static_cast<std::int32_t>(m.fixed_names.size());
    }
    m.fixed_names.push_back(f.json_path);
  }
  for (std::int32_t i = 0; i < m.particle_count(); ++i)
    if (region_of[i] >= 0) m.held.push_back(i), m.held_by.push_back(region_of[i]);
  for (std::int32_t i = 0; i < m.particle_count(); ++i)
    if (m.fixed_axes[i] == 7) m.clamped[i] = 1, m.inverse_mass[i] = 0.0;

  // force probes: their particles, in order
  m.force_probe_begin.push_back(0);
  for (const ForceProbeDesc& f : scene.force_probes) {
    std::vector<std::int32_t> sel;
    if (Status s = select_or_fail(scene, m, f, sel); !s) return s.error();
    m.force_probe_particles.insert(m.force_probe_particles.end(), sel.begin(), sel.end());
    m.force_probe_begin.push_back(static_cast<std::int32_t>(m.force_probe_particles.size()));
    m.force_probe_names.push_back(f.name);
  }

  // loads: the total force spread over the selected particles in proportion to volume
  for (const LoadDesc& l : scene.loads) {
    LoadModel load;
    if (Status s = select_or_fail(scene, m, l, load.particles); !s) return s.error();
    double total_volume = 0.0;
    bool any_free = false;
    for (std::int32_t i : load.particles) total_volume += m.volume[i], any_free |= !m.clamped[i];
    for (std::int32_t i : load.particles) load.weight.push_back(m.volume[i] / total_volume);
    load.total_force = l.force;
    load.start = l.start;
    load.ramp = l.ramp;
    if (!any_free) cfg.warnings.push_back(l.json_path + ": every particle it selects is clamped, so the load does nothing");
    m.loads.push_back(std::move(load));
  }

  // Jaws that grasp tissue in the accurate mode (the default): measured on the CT liver's grasp, its
  // quadratic fit inverts a particle of the paper law under the jaws where the linear correction keeps
  // them all, and it costs 2-4x a tick (README "Elasticity", "Two modes")
  const ElasticityDesc& el = scene.elasticity;
  if (el.enabled && el.correction && el.correction_order == 2)
    for (const InstrumentDesc& t : scene.instruments)
      if (std::any_of(t.parts.begin(), t.parts.end(), [](const InstrumentPartDesc& p) { return p.jaw != JawSide::kFixed; })) {
        cfg.warnings.push_back(t.json_path + ": its jaws grasp tissue in the accurate mode (the elasticity default, the quadratic correction), "
                               "which is less robust under closing jaws than the linear one and 2-4x the cost; interactive scenes "
                               "set \"elasticity\": {\"correction\": \"linear\"}");
        break;
      }

  // probes: interpolated from the body's particles within the skinning kernel's support (spiky, h =
  // kProbeSupport spacings, as the display surface's default), so the point must lie in the body or
  // on its surface: within h of a particle
  constexpr double kProbeSupport = 2.0;
  for (const ProbeDesc& p : scene.probes) {
    const int b = body_index(m, p.body);
    const BodyModel& body = m.bodies[static_cast<std::size_t>(b)];
    const Kernel kernel{KernelKind::kSpiky, kProbeSupport * body.spacing};
    ProbeModel probe;
    probe.name = p.name;
    probe.point = p.point;
    double best = std::numeric_limits<double>::infinity(), total = 0.0;
    for (std::int32_t i = body.first; i < body.first + body.count; ++i) {
      const double d = (m.rest_position[i] - p.point).norm();
      if (d < best) best = d, probe.particle = i;
      const double W = kernel.value(d);
      if (W > 0.0) probe.particles.push_back(i), probe.weights.push_back(W), total += W;
    }
    probe.distance = best;
    if (probe.particles.empty())
      return bad_input(scene.file, p.json_path + ".point",
                       "expected a point in or on body \"" + p.body + "\", found (" + num(p.point.x()) + ", " + num(p.point.y()) +
                           ", " + num(p.point.z()) + "), " + num(probe.distance) + " m from its nearest particle (the probe reads the particles within " +
                           num(kernel.h) + " m)");
    for (double& w : probe.weights) w /= total;
    cfg.probes.push_back(probe);
  }

  // elasticity: rest precompute, then the stability limit at rest
  m.cfl = scene.simulation.cfl;
  m.step_policy = scene.simulation.step_policy;
  precompute_elastic(m, scene.elasticity, scene.materials);
  for (std::size_t l = 0; l < scene.loads.size(); ++l)
    if (scene.loads[l].distribution == LoadDesc::Distribution::kTraction)
      if (Status s = traction_weights(scene.file, scene.loads[l].json_path, m, m.loads[l]); !s) return s.error();
  // auto: measured where the estimate's model of the operator does not hold (the split's implicit
  // part; the quadratic correction's surface coefficients and cell terms stiffen the fastest modes)
  const bool measure = m.integrator == IntegratorKind::kSplit || (scene.elasticity.correction && scene.elasticity.correction_order == 2);
  const StabilityGuard guard = scene.simulation.stability != StabilityGuard::kAuto ? scene.simulation.stability
                               : measure                                        ? StabilityGuard::kMeasured
                                                                                : StabilityGuard::kEstimate;
  if (guard == StabilityGuard::kMeasured && m.elastic.enabled) {
    ThreadPool pool(1);
    measure_stability(m, pool);
  }
  cfg.rest_stable_dt = rest_stable_substep(m);
  if (m.step_policy == StepPolicy::kRefuse && m.max_substep_dt > cfg.rest_stable_dt)
    return bad_input(scene.file, "simulation.max_substep",
                     "the step " + num(m.max_substep_dt) + " s exceeds the stable limit " + num(cfg.rest_stable_dt) +
                         " s at rest (CFL " + num(m.cfl) + ", p-wave speed of the stiffest body); use at most " +
                         num(cfg.rest_stable_dt) + " s, or \"step_policy\": \"adapt\" to substep automatically");
  if (std::isfinite(cfg.rest_stable_dt) && m.tick_dt / cfg.rest_stable_dt > 20000)
    return bad_input(scene.file, "simulation.haptic_rate",
                     "the stable step at rest, " + num(cfg.rest_stable_dt) + " s, would need more than 20000 substeps per tick; "
                     "use a softer material, a coarser spacing or a lower haptic_rate");

  if (m.settle_ticks > 0 && !m.elastic.enabled)
    return bad_input(scene.file, "simulation.settle",
                     "settling rests elastic bodies on their supports; with elasticity.enabled false the bodies only fall "
                     "(damped), so there is no rest shape to settle to");
  if (!scene.force_probes.empty() && !m.elastic.enabled)
    return bad_input(scene.file, scene.force_probes.front().json_path,
                     "a force probe reads the tissue's internal (elastic) force; with elasticity.enabled false there is none");
  if (Status st = build_contact(scene, m, cfg); !st) return st.error();
  if (const CameraDesc& cam = scene.render.camera; cam.kind == CameraDesc::kLaparoscope && !cam.instrument.empty()) {
    const bool named = std::any_of(m.instruments.begin(), m.instruments.end(), [&](const InstrumentModel& t) { return t.name == cam.instrument; });
    if (!named) return bad_input(scene.file, cam.json_path + ".instrument", "expected the name of an instrument to carry the scope, found \"" + cam.instrument + "\"");
  }
  if (scene.task) {
    auto task = build_task(*scene.task, m, scene.render.enabled && scene.render.camera.kind == CameraDesc::kLaparoscope, scene.file);
    if (!task) return task.error();
    cfg.task = std::move(*task);
  }
  plan_stages(scene, m, cfg);
  return built;
}

Expected<Model> build_model(const SceneDesc& scene, const BuildLimits& limits) {
  Expected<BuiltScene> built = build_scene(scene, limits);
  if (!built) return built.error();
  return std::move(built->model);
}

}  // namespace lapsph
