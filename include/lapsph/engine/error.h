// Errors as values at the build and I/O boundaries (the library never exits).
//
// An Error names where the bad input is (file and JSON path, or file alone) and why, in one line:
//   scenes/a.json: bodies[0].spacing: expected a positive length in m, found -0.002
#pragma once

#include <string>
#include <utility>
#include <variant>

namespace lapsph {

enum class ErrorKind {
  kBadInput,  // the user's file or arguments are wrong: exit code 2
  kInternal,  // lapsph failed on valid input (I/O failure, bug): exit code 1
};

struct Error {
  ErrorKind kind = ErrorKind::kBadInput;
  std::string file;     // the file the problem is in ("" when none)
  std::string path;     // JSON path inside it, e.g. "bodies[0].shape.radius" ("" when none)
  std::string message;  // what was expected versus found

  // "file: path: message" with empty parts left out, as one printable line: control characters and
  // bytes that are not UTF-8 escaped, each part cut to about 480 bytes.
  std::string what() const;
};

Error bad_input(std::string file, std::string path, std::string message);

// A number for a message, as an ostream writes it with `precision` significant digits.
std::string format_number(double v, int precision = 6);
Error internal_error(std::string file, std::string message);

// A value or an Error. Small on purpose: C++20 has no std::expected yet.
template <class T>
class [[nodiscard]] Expected {
 public:
  Expected(T value) : v_(std::move(value)) {}           // NOLINT(google-explicit-constructor)
  Expected(Error error) : v_(std::move(error)) {}       // NOLINT(google-explicit-constructor)
  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & { return std::get<0>(v_); }
  const T& value() const& { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  const Error& error() const { return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

// For operations that return nothing but may fail.
struct Ok {};
using Status = Expected<Ok>;

}  // namespace lapsph
