// Helpers for the contact tests: a scene built and stepped with its own script.
#pragma once

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "lapsph/app/haptics.h"
#include "lapsph/app/loop.h"
#include "lapsph/engine/rigid.h"
#include "lapsph/engine/step.h"
#include "test_scenes.h"

namespace lapsph::test {

struct Sim {
  SceneDesc scene;
  Model model;
  RunConfig config;
  State state;
  Scratch scratch;
  std::shared_ptr<RigidWorld> rigid;  // built from the model
};

inline Sim make_sim(const std::string& text) {
  auto scene = parse_scene(text, LAPSPH_SOURCE_DIR "/tests/contact.json");
  if (!scene) throw std::runtime_error(scene.error().what());
  auto built = build_scene(*scene);
  if (!built) throw std::runtime_error(built.error().what());
  Sim s{*scene, built->model, built->config, {}, {}, {}};
  s.state = initial_state(s.model);
  s.scratch = make_scratch(s.model);
  s.rigid = RigidWorld::create(s.model);
  return s;
}

// One tick with the scene's script, then the haptic safety filter as the loop applies it; false
// (and a message) when the tick failed.
inline bool tick(Sim& s, ThreadPool& pool) {
  const Controls c = scripted_controls(s.model, state_time(s.model, s.state));
  const std::int64_t before = s.state.tick;
  step_tick(s.model, c, s.state, s.scratch, pool, s.rigid.get());
  if (s.state.tick > before) filter_haptics(s.config.haptics, s.model, s.state);
  if (s.scratch.failure.failed) ADD_FAILURE() << s.scratch.failure.message;
  return !s.scratch.failure.failed;
}

}  // namespace lapsph::test
