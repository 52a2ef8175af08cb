#include "lapsph/engine/error.h"

#include <sstream>

namespace lapsph {

std::string Error::what() const {
  std::string s;
  if (!file.empty()) s += file + ": ";
  if (!path.empty()) s += path + ": ";
  return s + message;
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
