// Terminal progress bar (see include/lapsph/app/progress.h).
#include "lapsph/app/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

namespace lapsph {

ProgressBar::ProgressBar(std::FILE* stream, std::string label, bool force)
    : stream_(stream), label_(std::move(label)), drawing_(force || isatty(fileno(stream))) {}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::update(const std::string& stage, double fraction) {
  if (!drawing_ || finished_) return;
  constexpr int kWidth = 30;
  const int filled = static_cast<int>(std::lround(std::clamp(fraction, 0.0, 1.0) * kWidth));
  std::fprintf(stream_, "\r  %s [%.*s%*s] %3d%% %-14s", label_.c_str(), filled, "##############################", kWidth - filled, "",
               static_cast<int>(std::lround(100 * std::clamp(fraction, 0.0, 1.0))), stage.c_str());
  std::fflush(stream_);
}

void ProgressBar::finish() {
  if (!drawing_ || finished_) return;
  finished_ = true;
  std::fprintf(stream_, "\r%*s\r", 80, "");
  std::fflush(stream_);
}

}  // namespace lapsph
