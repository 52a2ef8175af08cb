// Fuzz harness: a session recording (instruments.csv) read by ReplayDevice for a scene with two
// instruments. It opens or gives an error; an opened recording replays every tick it holds.
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "fuzz_input.h"
#include "lapsph/app/haptics.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/build/build_model.h"

namespace {

const lapsph::Model& model() {
  static const lapsph::Model m = [] {
    auto scene = lapsph::parse_scene(R"({"format": "lapsph-scene", "version": 1,
      "simulation": {"duration": 0.01, "haptic_rate": 1000},
      "materials": {"m": {"youngs_modulus": 5000, "poisson_ratio": 0.4, "density": 1000}},
      "bodies": [{"name": "pad", "material": "m", "spacing": 0.01, "shape": {"type": "box", "center": [0, 0, 0], "size": [0.02, 0.02, 0.02]}}],
      "instruments": [
        {"name": "probe", "parts": [{"sphere": {"radius": 0.005}}], "trocar": [0, 0, 0.1], "direction": [0, 0, -1],
         "keyframes": [{"time": 0, "insertion": 0.05}]},
        {"name": "hook", "parts": [{"sphere": {"radius": 0.004}}], "trocar": [0.05, 0, 0.1], "direction": [0, 0, -1],
         "keyframes": [{"time": 0, "insertion": 0.05}]}]})", "fuzz_scene.json");
    if (!scene) std::abort();
    auto built = lapsph::build_scene(*scene);
    if (!built) std::abort();
    return built->model;
  }();
  return m;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = lapsph::fuzz::write_input("instruments.csv", data, size);
  auto device = lapsph::ReplayDevice::open(path, model());
  if (!device) {
    (void)device.error().what();
    return 0;
  }
  std::vector<lapsph::ToolControls> controls(model().instruments.size());
  (void)device->start(model(), 0, controls);
  for (std::int64_t tick = 0; tick < device->last_tick(); ++tick)
    if (!device->read(model(), tick, controls)) std::abort();  // a tick it holds must replay
  if (device->read(model(), device->last_tick(), controls)) std::abort();  // and none past its end
  return 0;
}
