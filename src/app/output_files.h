// Internal helpers shared by the output writers.
#pragma once

#include <charconv>
#include <string>

#include "lapsph/engine/error.h"
#include "lapsph/organ/prepare.h"  // write_file_atomically

namespace lapsph {

// Shortest text that reads back to the same double.
inline void append_number(std::string& out, double v) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

}  // namespace lapsph
