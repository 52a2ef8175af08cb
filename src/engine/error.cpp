#include "lapsph/engine/error.h"

#include <sstream>

namespace lapsph {

namespace {

// One line a terminal shows as it is: control characters escaped (\n, \t, \xNN), bytes that are not
// valid UTF-8 written as \xNN (a file's own bytes echoed in a message can then neither break the
// line nor forge a second message), and a part longer than 480 bytes cut in its middle.
std::string printable(const std::string& in) {
  std::string out;
  auto hex = [&out](unsigned char c) {
    const char* digits = "0123456789abcdef";
    out += "\\x";
    out += digits[c >> 4];
    out += digits[c & 15];
  };
  for (std::size_t i = 0; i < in.size();) {
    const auto c = static_cast<unsigned char>(in[i]);
    if (c == '\n') out += "\\n", ++i;
    else if (c == '\r') out += "\\r", ++i;
    else if (c == '\t') out += "\\t", ++i;
    else if (c < 0x20 || c == 0x7f) hex(c), ++i;
    else if (c < 0x80) out += static_cast<char>(c), ++i;
    else {
      // a UTF-8 sequence: its length from the lead byte, then continuation bytes 10xxxxxx
      const int len = (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xe ? 3 : (c >> 3) == 0x1e ? 4 : 0;
      bool ok = len > 0 && i + static_cast<std::size_t>(len) <= in.size();
      for (int k = 1; ok && k < len; ++k) ok = (static_cast<unsigned char>(in[i + static_cast<std::size_t>(k)]) >> 6) == 0x2;
      if (ok) out.append(in, i, static_cast<std::size_t>(len)), i += static_cast<std::size_t>(len);
      else hex(c), ++i;
    }
  }
  constexpr std::size_t kKeep = 480;
  if (out.size() > kKeep) {
    std::size_t head = 320, tail = out.size() - 120;
    while (head > 0 && (static_cast<unsigned char>(out[head]) >> 6) == 0x2) --head;  // not inside a character
    while (tail < out.size() && (static_cast<unsigned char>(out[tail]) >> 6) == 0x2) ++tail;
    out = out.substr(0, head) + " [... " + std::to_string(tail - head) + " bytes cut ...] " + out.substr(tail);
  }
  return out;
}

}  // namespace

std::string Error::what() const {
  std::string s;
  if (!file.empty()) s += printable(file) + ": ";
  if (!path.empty()) s += printable(path) + ": ";
  return s + printable(message);
}

Error bad_input(std::string file, std::string path, std::string message) {
  return Error{ErrorKind::kBadInput, std::move(file), std::move(path), std::move(message)};
}

Error internal_error(std::string file, std::string message) {
  return Error{ErrorKind::kInternal, std::move(file), "", std::move(message)};
}

std::string format_number(double v, int precision) {
  std::ostringstream s;
  s.precision(precision);
  s << v;
  return s.str();
}

}  // namespace lapsph
