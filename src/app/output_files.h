// Internal helpers shared by the output writers.
#pragma once

#include <charconv>
#include <string>

#include "lapsph/engine/error.h"

namespace lapsph {

// Writes to a temporary beside `path` (unique_partial_name), then renames: readers never see a
// half-written file, and concurrent writers never share a temporary.
Status write_file_atomically(const std::string& path, const std::string& contents);

// Shortest text that reads back to the same double.
inline void append_number(std::string& out, double v) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

}  // namespace lapsph
