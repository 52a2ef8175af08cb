// The pressure-mask study (paper Fig. 6, right): one scene, run with and without eq. 11.
#include "lapsph/haptics.h"
#include "lapsph/loop.h"
#include "lapsph/step.h"

namespace lapsph {

Expected<MaskStudy> run_mask_study(const SceneDesc& scene, int threads, double from) {
  if (scene.instruments.empty()) return bad_input(scene.file, "instruments", "the mask study drags an instrument: the scene has none");
  MaskStudy study;
  study.from = from;
  ThreadPool pool(threads);
  for (bool mask : {true, false}) {
    SceneDesc variant = scene;
    variant.contact.pressure_mask = mask;
    auto model = build_model(variant);
    if (!model) return model.error();
    State state = initial_state(*model, variant);
    Scratch scratch = make_scratch(*model);
    std::vector<Vec3>& force = mask ? study.with_mask : study.without_mask;
    for (std::int64_t k = 0; k < model->ticks_total; ++k) {
      step_tick(*model, scripted_controls(*model, state_time(*model, state)), state, scratch, pool);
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

}  // namespace lapsph
