// The pressure-mask study (paper Fig. 6, right): one scene, run with and without eq. 11.
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "lapsph/app/haptics.h"
#include "lapsph/render/image.h"
#include "lapsph/engine/rigid.h"
#include "lapsph/engine/step.h"

namespace fs = std::filesystem;

namespace lapsph {

Expected<MaskStudy> run_mask_study(const SceneDesc& scene, int threads, double from) {
  if (scene.instruments.empty()) return bad_input(scene.file, "instruments", "the mask study drags an instrument: the scene has none");
  MaskStudy study;
  study.from = from;
  ThreadPool pool(threads);
  for (bool mask : {true, false}) {
    SceneDesc variant = scene;
    variant.contact.pressure_mask = mask;
    auto built = build_scene(variant);
    if (!built) return built.error();
    const Model* model = &built->model;
    State state = initial_state(*model);
    if (TickFailure f; !settle(*model, state, pool, f)) return bad_input(scene.file, "simulation.settle", f.message);
    Scratch scratch = make_scratch(*model);
    const std::shared_ptr<RigidWorld> rigid = RigidWorld::create(*model);
    std::vector<Vec3>& force = mask ? study.with_mask : study.without_mask;
    for (std::int64_t k = 0; k < built->config.ticks_total; ++k) {
      step_tick(*model, scripted_controls(*model, state_time(*model, state)), state, scratch, pool, rigid.get());
      if (scratch.failure.failed) return internal_error(scene.file, (mask ? "with" : "without") + std::string(" the mask: ") + scratch.failure.message);
      force.push_back(state.tools[0].contact_force);
      if (mask) study.time.push_back(state_time(*model, state));
    }
  }
  std::vector<Vec3> with, without;
  for (std::size_t k = 0; k < study.time.size(); ++k)
    if (study.time[k] >= from) with.push_back(study.with_mask[k]), without.push_back(study.without_mask[k]);
  const double dt = study.time.size() > 1 ? study.time[1] - study.time[0] : 1.0;
  study.roughness_with = roughness(with, dt);
  study.roughness_without = roughness(without, dt);
  for (const Vec3& f : with) study.mean_with += f.norm() / static_cast<double>(with.size());
  for (const Vec3& f : without) study.mean_without += f.norm() / static_cast<double>(without.size());
  return study;
}

Status write_mask_study(const std::string& out, const std::string& scene_name, const MaskStudy& study) {
  std::string csv = "time,with_fx,with_fy,with_fz,without_fx,without_fy,without_fz\n";
  std::vector<double> with, without;
  char row[256];
  for (std::size_t k = 0; k < study.time.size(); ++k) {
    const Vec3 &a = study.with_mask[k], &b = study.without_mask[k];
    std::snprintf(row, sizeof row, "%.6f,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", study.time[k], a.x(), a.y(), a.z(), b.x(), b.y(), b.z());
    csv += row;
    with.push_back(a.norm()), without.push_back(b.norm());
  }
  std::ofstream f(fs::path(out) / "mask_study.csv", std::ios::trunc);
  f << csv;
  if (!f) return internal_error((fs::path(out) / "mask_study.csv").string(), "write failed");
  char title[256];
  std::snprintf(title, sizeof title, "%s: contact force; roughness %.3g N/s with the mask, %.3g N/s without (%.2fx)",
                scene_name.c_str(), study.roughness_with, study.roughness_without, study.roughness_without / study.roughness_with);
  const Image plot = plot_lines(study.time, {{"without pressure mask", without, {220, 60, 40}, {}, false}, {"with pressure mask (eq. 11)", with, {30, 90, 200}, {}, false}},
                                title, "time (s)", "|F| (N)");
  if (Status st = write_png((fs::path(out) / "mask_study.png").string(), plot); !st) return st;
  return Ok{};
}

}  // namespace lapsph
