// Internal helpers shared by the output writers.
#pragma once

#include <charconv>
#include <cmath>
#include <cstdio>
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

// A JSON number (the shortest text that reads back the same), null when not finite.
inline std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  std::string s;
  append_number(s, v);
  return s;
}

// A JSON string: quotes, backslashes and control characters escaped.
inline std::string json_string(const std::string& text) {
  std::string s = "\"";
  for (char c : text) {
    switch (c) {
      case '"': s += "\\\""; break;
      case '\\': s += "\\\\"; break;
      case '\n': s += "\\n"; break;
      case '\t': s += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          s += buf;
        } else {
          s += c;
        }
    }
  }
  return s + "\"";
}

}  // namespace lapsph
