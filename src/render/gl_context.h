// An OpenGL 4.5 core context without a window, through EGL (used by src/render/renderer.cpp only).
#pragma once

#include <memory>
#include <string>

#include "lapsph/engine/error.h"

namespace lapsph {

class GlContext {
 public:
  // Tries Mesa's surfaceless platform, then EGL devices (a GPU driver's); $LAPSPH_EGL_PLATFORM
  // ("surfaceless" or "device") picks one. The error names each platform tried and its EGL error.
  static Expected<std::unique_ptr<GlContext>> create();
  ~GlContext();
  GlContext(const GlContext&) = delete;
  GlContext& operator=(const GlContext&) = delete;
  const std::string& platform() const { return platform_; }
  // Makes this context current on the calling thread (several renderers may live in one process).
  bool make_current() const;
  // Releases it from the calling thread if it is current there, so that another thread can make it current.
  void release_current() const;

 private:
  GlContext() = default;
  void* display_ = nullptr;
  void* context_ = nullptr;
  std::string platform_;
};

}  // namespace lapsph
