// Human-readable descriptions for `lapsph validate` and the run's console output.
#pragma once

#include <string>

#include "lapsph/build/build_model.h"

namespace lapsph {

std::string describe_model(const BuiltScene& scene);

}  // namespace lapsph
