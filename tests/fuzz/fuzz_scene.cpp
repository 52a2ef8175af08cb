// Fuzz harness: the scene parser (scene JSON text to SceneDesc). Any input must parse or give an
// error; never a crash, a hang or an exception out of parse_scene.
#include <cstdint>
#include <string>

#include "lapsph/app/scene_json.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto scene = lapsph::parse_scene(text, "fuzz.json");
  if (!scene) (void)scene.error().what();  // the message is built, escaped and cut
  return 0;
}
