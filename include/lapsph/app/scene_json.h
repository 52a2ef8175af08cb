// Scene files: JSON (with // and /* */ comments) to a checked SceneDesc (include/lapsph/build/scene.h).
// The format is documented in README.md ("Scene format"). nlohmann/json is used in
// src/app/scene_json.cpp and nowhere else.
#pragma once

#include <string>

#include "lapsph/build/scene.h"

namespace lapsph {

inline constexpr const char* kSceneFormat = "lapsph-scene";
inline constexpr int kSceneVersion = 1;

// Reads, parses and checks a scene file. Comments (// and /* */) are allowed; unknown keys,
// duplicate keys, wrong types and out-of-range values are errors naming file, JSON path and reason.
Expected<SceneDesc> load_scene(const std::string& path);

// Same, from text in memory; `file` is used in messages and for relative paths.
Expected<SceneDesc> parse_scene(const std::string& text, const std::string& file);

}  // namespace lapsph
