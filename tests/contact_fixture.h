// Helpers for the contact tests: a scene built and stepped with its own script.
#pragma once

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "lapsph/loop.h"
#include "lapsph/step.h"
#include "test_scenes.h"

namespace lapsph::test {

struct Sim {
  SceneDesc scene;
  Model model;
  State state;
  Scratch scratch;
};

inline Sim make_sim(const std::string& text) {
  auto scene = parse_scene(text, LAPSPH_SOURCE_DIR "/tests/contact.json");
  if (!scene) throw std::runtime_error(scene.error().what());
  auto model = build_model(*scene);
  if (!model) throw std::runtime_error(model.error().what());
  Sim s{*scene, *model, {}, {}};
  s.state = initial_state(s.model, s.scene);
  s.scratch = make_scratch(s.model);
  return s;
}

// One tick with the scene's script; false (and a message) when the tick failed.
inline bool tick(Sim& s, ThreadPool& pool) {
  const Controls c = scripted_controls(s.model, state_time(s.model, s.state));
  step_tick(s.model, c, s.state, s.scratch, pool);
  if (s.scratch.failure.failed) ADD_FAILURE() << s.scratch.failure.message;
  return !s.scratch.failure.failed;
}

}  // namespace lapsph::test
