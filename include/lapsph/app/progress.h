// A progress bar for long preparations: drawn on a terminal, silent when the stream is not one
// (a pipe, a log file, CI).
#pragma once

#include <cstdio>
#include <string>

namespace lapsph {

class ProgressBar {
 public:
  // `label` prefixes the bar ("liver"). Draws only when `stream` is a terminal, unless forced.
  ProgressBar(std::FILE* stream, std::string label, bool force = false);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void update(const std::string& stage, double fraction);
  void finish();  // clears the line
  bool drawing() const { return drawing_; }

 private:
  std::FILE* stream_;
  std::string label_;
  bool drawing_;
  bool finished_ = false;
};

}  // namespace lapsph
