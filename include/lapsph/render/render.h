// Off-screen rendering (paper Sec. 4, display; eq. 12 skinning): organs as skinned, lit surfaces seen
// through a laparoscope or a free camera, drawn with OpenGL 4.5 core in an EGL context without a
// window (Mesa's surfaceless platform: llvmpipe without a GPU), read back as RGB images.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "lapsph/build/build_model.h"
#include "lapsph/engine/scratch.h"
#include "lapsph/engine/state.h"

namespace lapsph {

// RGB, 8 bits a channel, top row first.
struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;
};

// Where the camera is at a time: eye, unit forward and up, vertical field of view, and the light.
struct CameraPose {
  Vec3 eye = Vec3::Zero(), forward = Vec3(0, 0, -1), up = Vec3(0, 1, 0);
  double fov_rad = 1.2217;
  Vec3 light = Vec3::Zero();     // the light sits at the scope tip (at the eye for a free camera)
  double light_range = 0.08;     // m
  Vec3 shaft = Vec3(0, 0, -1);   // laparoscope: the shaft's direction (forward for a free camera)
};

// The laparoscope's pose from its script (keyframes interpolated linearly) or the free camera's.
CameraPose camera_pose(const CameraDesc& camera, double time);
// The camera as `state` has it: a scope carried by an instrument where its controls are, else the
// pose at the state's time as above.
CameraPose camera_pose(const CameraDesc& camera, const Model& model, const State& state);
// The camera that draws the frames: `run --camera`'s free camera, else the scene's.
inline const CameraDesc& viewing_camera(const RenderDesc& d) { return d.viewer ? *d.viewer : d.camera; }
// The instrument that carries the scope, or -1.
std::int32_t scope_instrument(const CameraDesc& camera, const Model& model);

// 4x4 column-major view and projection matrices (OpenGL conventions), near 1 mm, far 2 m.
using Mat4 = Eigen::Matrix4d;
Mat4 view_matrix(const CameraPose& pose);
Mat4 projection_matrix(double fov_rad, double aspect, double near_m = 1e-3, double far_m = 2.0);

// The folder holding the GLSL shaders: $LAPSPH_SHADER_DIR, else the build tree's shaders/ (known at
// build time), else <executable>/../share/lapsph/shaders.
std::string default_shader_dir();

class Renderer {
 public:
  // Starts EGL and OpenGL, compiles the shaders and uploads the meshes. An error names the EGL
  // platform tried and the EGL error code, or the shader file and the compiler's log.
  static Expected<std::unique_ptr<Renderer>> create(const BuiltScene& scene, const RenderDesc& desc, const std::string& shader_dir);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Skins the organ surfaces (eq. 12) to `state`, draws the frame and reads it back. `found` feeds
  // the contact-points debug view (what the tick that made `state` found).
  Status render(const BuiltScene& scene, const State& state, Image& out, const TickFindings& found = {});
  // The same with a given camera pose.
  Status render(const BuiltScene& scene, const State& state, const CameraPose& pose, Image& out, const TickFindings& found = {});

  // Draws the meshes as last uploaded, without skinning or upload, and reads the frame back: the
  // bare draw that benchmarks set beside a full frame.
  Status redraw(const CameraPose& pose, Image& out);

  // The vertex buffer of the `organ`-th drawn surface as the last render left it (positions and
  // normals, read back from OpenGL): what was drawn, whichever side skinned it.
  Status read_surface(std::size_t organ, std::vector<Vec3>& positions, std::vector<Vec3>& normals) const;

  // Frees the OpenGL context from the calling thread: the next call to render, from any thread,
  // takes it (one thread at a time; an OpenGL context is current on one thread).
  void release_thread();

  const std::string& gl_renderer() const;  // GL_RENDERER
  const std::string& gl_version() const;   // GL_VERSION
  // Seconds of the last frame's parts: skinning and normals (on the CPU, or the GPU passes' upload
  // and dispatch), upload of the rest, draw and read-back.
  double last_skin_seconds() const;
  double last_upload_seconds() const;
  double last_draw_seconds() const;

  struct Impl;

 private:
  explicit Renderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};


}  // namespace lapsph
