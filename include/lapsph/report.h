// Human-readable descriptions for `lapsph validate` and the run's console output.
#pragma once

#include <string>

#include "lapsph/model.h"

namespace lapsph {

std::string describe_model(const Model& model);

// Available physical memory in bytes (MemAvailable), or 0 when unknown.
std::uint64_t available_memory_bytes();

}  // namespace lapsph
