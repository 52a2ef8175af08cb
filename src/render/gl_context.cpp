// EGL: an OpenGL 4.5 core context with no surface (EGL_KHR_surfaceless_context and
// EGL_KHR_no_config_context); the renderer draws into its own framebuffer object. EGL is used here
// and nowhere else; libepoxy resolves its entry points.
#include "gl_context.h"

#include <epoxy/egl.h>

#include <cstdio>
#include <cstdlib>
#include <vector>

namespace lapsph {
namespace {

std::string egl_error_text(EGLint e) {
  const char* name = "unknown";
  switch (e) {
    case EGL_SUCCESS: name = "EGL_SUCCESS"; break;
    case EGL_NOT_INITIALIZED: name = "EGL_NOT_INITIALIZED"; break;
    case EGL_BAD_ACCESS: name = "EGL_BAD_ACCESS"; break;
    case EGL_BAD_ALLOC: name = "EGL_BAD_ALLOC"; break;
    case EGL_BAD_ATTRIBUTE: name = "EGL_BAD_ATTRIBUTE"; break;
    case EGL_BAD_CONFIG: name = "EGL_BAD_CONFIG"; break;
    case EGL_BAD_CONTEXT: name = "EGL_BAD_CONTEXT"; break;
    case EGL_BAD_DISPLAY: name = "EGL_BAD_DISPLAY"; break;
    case EGL_BAD_MATCH: name = "EGL_BAD_MATCH"; break;
    case EGL_BAD_PARAMETER: name = "EGL_BAD_PARAMETER"; break;
  }
  char buf[64];
  std::snprintf(buf, sizeof buf, "EGL error 0x%04x (%s)", static_cast<unsigned>(e), name);
  return buf;
}

// A core 4.5 context on `display`, current with no surface; "" or what failed.
std::string start(EGLDisplay display, EGLContext& context) {
  EGLint major = 0, minor = 0;
  if (!eglInitialize(display, &major, &minor)) return "eglInitialize failed, " + egl_error_text(eglGetError());
  if (!eglBindAPI(EGL_OPENGL_API)) return "eglBindAPI(EGL_OPENGL_API) failed, " + egl_error_text(eglGetError());
  const EGLint attributes[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 5,
                               EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  context = eglCreateContext(display, EGL_NO_CONFIG_KHR, EGL_NO_CONTEXT, attributes);
  if (context == EGL_NO_CONTEXT) {
    const EGLint e = eglGetError();
    eglTerminate(display);
    return "no OpenGL 4.5 core context, " + egl_error_text(e);
  }
  if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context)) {
    const EGLint e = eglGetError();
    eglDestroyContext(display, context);
    eglTerminate(display);
    return "eglMakeCurrent without a surface failed, " + egl_error_text(e);
  }
  return "";
}

}  // namespace

Expected<std::unique_ptr<GlContext>> GlContext::create() {
  const char* forced = std::getenv("LAPSPH_EGL_PLATFORM");
  const std::string only = forced ? forced : "";
  if (!only.empty() && only != "surfaceless" && only != "device")
    return bad_input("", "LAPSPH_EGL_PLATFORM", "expected surfaceless or device, found \"" + only + "\"");
  std::string tried;
  std::unique_ptr<GlContext> c(new GlContext);
  if (!epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_platform_base"))
    return internal_error("", "EGL: the client has no EGL_EXT_platform_base (is libegl-mesa0 installed?)");
  if (only.empty() || only == "surfaceless") {
    EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    EGLContext ctx = EGL_NO_CONTEXT;
    const std::string why = d == EGL_NO_DISPLAY ? "no display, " + egl_error_text(eglGetError()) : start(d, ctx);
    if (why.empty()) {
      c->display_ = d, c->context_ = ctx, c->platform_ = "EGL surfaceless (EGL_PLATFORM_SURFACELESS_MESA)";
      return c;
    }
    tried += "surfaceless (EGL_PLATFORM_SURFACELESS_MESA): " + why;
  }
  if (only.empty() || only == "device") {
    std::string why;
    if (!epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_device_enumeration")) {
      why = "no EGL_EXT_device_enumeration";
    } else {
      EGLint n = 0;
      eglQueryDevicesEXT(0, nullptr, &n);
      std::vector<EGLDeviceEXT> devices(static_cast<std::size_t>(std::max(n, 0)));
      if (n > 0) eglQueryDevicesEXT(n, devices.data(), &n);
      if (n <= 0) why = "no EGL devices";
      for (EGLint i = 0; i < n; ++i) {
        EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, devices[static_cast<std::size_t>(i)], nullptr);
        EGLContext ctx = EGL_NO_CONTEXT;
        const std::string w = d == EGL_NO_DISPLAY ? "no display, " + egl_error_text(eglGetError()) : start(d, ctx);
        if (w.empty()) {
          c->display_ = d, c->context_ = ctx, c->platform_ = "EGL device " + std::to_string(i) + " (EGL_PLATFORM_DEVICE_EXT)";
          return c;
        }
        why += (why.empty() ? "" : "; ") + ("device " + std::to_string(i) + ": " + w);
      }
    }
    tried += (tried.empty() ? "" : "; ") + ("device (EGL_PLATFORM_DEVICE_EXT): " + why);
  }
  return internal_error("", "EGL could not start: " + tried);
}

bool GlContext::make_current() const {
  return eglGetCurrentContext() == context_ || eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_);
}

void GlContext::release_current() const {
  if (eglGetCurrentContext() == context_) eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
}

GlContext::~GlContext() {
  if (!display_) return;
  eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  if (context_) eglDestroyContext(display_, context_);
  // The display is left initialised: an EGL display is per process (a later context gets the same
  // one), and terminating it unloads Mesa's driver, whose globals are then the only references to
  // a few small allocations it keeps, which LeakSanitizer would report as leaks of ours.
}

}  // namespace lapsph
