// The frame: organs skinned to their particles on the CPU (eq. 12), lit from the scope tip, plus the
// debug views (particles coloured by strain, the occupied grid cells of paper Fig. 4, the load force
// as an arrow), drawn with OpenGL 4.5 core into a framebuffer object and read back. OpenGL is used
// here and nowhere else (libepoxy loads it).
#include <epoxy/gl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "gl_context.h"
#include "lapsph/elastic.h"
#include "lapsph/instrument.h"
#include "lapsph/render.h"
#include "lapsph/skinning.h"

namespace lapsph {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

Expected<std::string> read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return bad_input(path, "", "missing shader file (the shader folder is set by LAPSPH_SHADER_DIR)");
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

Expected<GLuint> compile(const std::string& dir, const std::string& name) {
  GLuint stages[2] = {0, 0};
  const char* ext[2] = {".vert", ".frag"};
  const GLenum kind[2] = {GL_VERTEX_SHADER, GL_FRAGMENT_SHADER};
  for (int s = 0; s < 2; ++s) {
    const std::string path = (std::filesystem::path(dir) / (name + ext[s])).string();
    auto text = read_text(path);
    if (!text) return text.error();
    stages[s] = glCreateShader(kind[s]);
    const char* src = text->c_str();
    glShaderSource(stages[s], 1, &src, nullptr);
    glCompileShader(stages[s]);
    GLint ok = 0;
    glGetShaderiv(stages[s], GL_COMPILE_STATUS, &ok);
    if (!ok) {
      char log[2048];
      glGetShaderInfoLog(stages[s], sizeof log, nullptr, log);
      return bad_input(path, "", std::string("the shader does not compile: ") + log);
    }
  }
  const GLuint program = glCreateProgram();
  glAttachShader(program, stages[0]);
  glAttachShader(program, stages[1]);
  glLinkProgram(program);
  glDeleteShader(stages[0]);
  glDeleteShader(stages[1]);
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetProgramInfoLog(program, sizeof log, nullptr, log);
    return bad_input((std::filesystem::path(dir) / name).string(), "", std::string("the shaders do not link: ") + log);
  }
  return program;
}

struct OrganMesh {
  std::int32_t body = 0;
  GLuint vao = 0, vbo = 0, ebo = 0;
  GLsizei indices = 0;
  Vec3 color = Vec3::Ones();
  std::vector<Vec3> rest_particles, moved, skinned, normals;
  std::vector<float> interleaved;  // position, normal
};

// One rigid part of an instrument: a static mesh in the instrument frame, posed by `model`.
struct InstrumentMesh {
  std::int32_t tool = 0, part = 0;
  GLuint vao = 0, vbo = 0, ebo = 0;
  GLsizei indices = 0;
};

void set_matrix(GLuint program, const char* name, const Mat4& m) {
  const Eigen::Matrix4f f = m.cast<float>();
  glUniformMatrix4fv(glGetUniformLocation(program, name), 1, GL_FALSE, f.data());
}
void set_vec3(GLuint program, const char* name, const Vec3& v) {
  glUniform3f(glGetUniformLocation(program, name), static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z()));
}

}  // namespace

struct Renderer::Impl {
  std::unique_ptr<GlContext> context;
  RenderDesc desc;
  std::string renderer, version;
  GLuint framebuffer = 0, color = 0, depth = 0;
  GLuint organ_program = 0, points_program = 0, lines_program = 0;
  std::vector<OrganMesh> organs;
  std::vector<InstrumentMesh> instruments;
  std::vector<Mat4> instrument_pose;  // (instruments) each part's model matrix, from the last render
  GLuint points_vao = 0, points_vbo = 0, lines_vao = 0, lines_vbo = 0;
  std::vector<float> point_data, line_data;
  std::size_t grid_lines = 0;  // line_data: the grid's lines first, then the arrows'
  double point_size = 0;       // sprite pixels at 1 m
  std::vector<Vec3> displacement;
  double skin_s = 0, upload_s = 0, draw_s = 0;

  ~Impl() {
    if (!context || !context->make_current()) return;
    for (InstrumentMesh& i : instruments) glDeleteBuffers(1, &i.vbo), glDeleteBuffers(1, &i.ebo), glDeleteVertexArrays(1, &i.vao);
    for (OrganMesh& o : organs) glDeleteBuffers(1, &o.vbo), glDeleteBuffers(1, &o.ebo), glDeleteVertexArrays(1, &o.vao);
    glDeleteBuffers(1, &points_vbo), glDeleteVertexArrays(1, &points_vao);
    glDeleteBuffers(1, &lines_vbo), glDeleteVertexArrays(1, &lines_vao);
    glDeleteProgram(organ_program), glDeleteProgram(points_program), glDeleteProgram(lines_program);
    glDeleteRenderbuffers(1, &color), glDeleteRenderbuffers(1, &depth), glDeleteFramebuffers(1, &framebuffer);
  }
};

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::~Renderer() = default;
const std::string& Renderer::gl_renderer() const { return impl_->renderer; }
const std::string& Renderer::gl_version() const { return impl_->version; }
double Renderer::last_skin_seconds() const { return impl_->skin_s; }
double Renderer::last_upload_seconds() const { return impl_->upload_s; }
double Renderer::last_draw_seconds() const { return impl_->draw_s; }

Expected<std::unique_ptr<Renderer>> Renderer::create(const Model& model, const RenderDesc& desc, const std::string& shader_dir) {
  if (desc.width < 1 || desc.height < 1 || desc.width > 8192 || desc.height > 8192)
    return bad_input("", "render.width/height", "expected 1 to 8192 pixels, found " + std::to_string(desc.width) + "x" + std::to_string(desc.height));
  auto impl = std::make_unique<Impl>();
  impl->desc = desc;
  auto context = GlContext::create();
  if (!context) return context.error();
  impl->context = std::move(*context);
  impl->renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  impl->version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  for (auto [name, program] : {std::pair{"organ", &impl->organ_program}, {"points", &impl->points_program}, {"lines", &impl->lines_program}}) {
    auto p = compile(shader_dir, name);
    if (!p) return p.error();
    *program = *p;
  }
  // the framebuffer: 8-bit RGBA and a 24-bit depth buffer, no multisampling (so frames are exact)
  glGenFramebuffers(1, &impl->framebuffer);
  glBindFramebuffer(GL_FRAMEBUFFER, impl->framebuffer);
  glGenRenderbuffers(1, &impl->color);
  glBindRenderbuffer(GL_RENDERBUFFER, impl->color);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, desc.width, desc.height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, impl->color);
  glGenRenderbuffers(1, &impl->depth);
  glBindRenderbuffer(GL_RENDERBUFFER, impl->depth);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, desc.width, desc.height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, impl->depth);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    return internal_error("", "the OpenGL framebuffer is incomplete at " + std::to_string(desc.width) + "x" + std::to_string(desc.height));
  // organ meshes: static indices, positions and normals streamed each frame
  for (std::size_t b = 0; b < model.bodies.size(); ++b) {
    const BodyModel& body = model.bodies[b];
    if (body.surface.triangles.empty()) continue;
    OrganMesh o;
    o.body = static_cast<std::int32_t>(b);
    o.color = body.color;
    o.rest_particles.assign(model.rest_position.begin() + body.first, model.rest_position.begin() + body.first + body.count);
    glGenVertexArrays(1, &o.vao);
    glBindVertexArray(o.vao);
    glGenBuffers(1, &o.vbo);
    glBindBuffer(GL_ARRAY_BUFFER, o.vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(body.surface.vertices.size() * 6 * sizeof(float)), nullptr, GL_STREAM_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
    std::vector<std::uint32_t> index;
    for (const auto& t : body.surface.triangles)
      for (std::int32_t v : t) index.push_back(static_cast<std::uint32_t>(v));
    glGenBuffers(1, &o.ebo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, o.ebo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(index.size() * sizeof(std::uint32_t)), index.data(), GL_STATIC_DRAW);
    o.indices = static_cast<GLsizei>(index.size());
    impl->organs.push_back(std::move(o));
  }
  // instrument parts: static meshes in their own frame, with area-weighted vertex normals
  for (std::size_t t = 0; t < model.instruments.size(); ++t)
    for (std::size_t p = 0; p < model.instruments[t].parts.size(); ++p) {
      const TriangleMesh& mesh = model.instruments[t].parts[p].mesh;
      if (mesh.triangles.empty()) continue;
      std::vector<Vec3> normals(mesh.vertices.size(), Vec3::Zero());
      for (const auto& tri : mesh.triangles) {
        const Vec3 n = (mesh.vertices[tri[1]] - mesh.vertices[tri[0]]).cross(mesh.vertices[tri[2]] - mesh.vertices[tri[0]]);
        for (std::int32_t v : tri) normals[static_cast<std::size_t>(v)] += n;
      }
      std::vector<float> data;
      for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        const Vec3 n = normals[v].norm() > 0 ? Vec3(normals[v].normalized()) : Vec3::UnitZ();
        for (double x : {mesh.vertices[v].x(), mesh.vertices[v].y(), mesh.vertices[v].z(), n.x(), n.y(), n.z()}) data.push_back(static_cast<float>(x));
      }
      std::vector<std::uint32_t> index;
      for (const auto& tri : mesh.triangles)
        for (std::int32_t v : tri) index.push_back(static_cast<std::uint32_t>(v));
      InstrumentMesh im;
      im.tool = static_cast<std::int32_t>(t), im.part = static_cast<std::int32_t>(p);
      glGenVertexArrays(1, &im.vao);
      glBindVertexArray(im.vao);
      glGenBuffers(1, &im.vbo);
      glBindBuffer(GL_ARRAY_BUFFER, im.vbo);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(data.size() * sizeof(float)), data.data(), GL_STATIC_DRAW);
      glEnableVertexAttribArray(0);
      glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
      glEnableVertexAttribArray(1);
      glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
      glGenBuffers(1, &im.ebo);
      glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, im.ebo);
      glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(index.size() * sizeof(std::uint32_t)), index.data(), GL_STATIC_DRAW);
      im.indices = static_cast<GLsizei>(index.size());
      impl->instruments.push_back(im);
    }
  impl->instrument_pose.assign(impl->instruments.size(), Mat4::Identity());
  glGenVertexArrays(1, &impl->points_vao);
  glBindVertexArray(impl->points_vao);
  glGenBuffers(1, &impl->points_vbo);
  glBindBuffer(GL_ARRAY_BUFFER, impl->points_vbo);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 4 * sizeof(float), nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 1, GL_FLOAT, GL_FALSE, 4 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
  glGenVertexArrays(1, &impl->lines_vao);
  glBindVertexArray(impl->lines_vao);
  glGenBuffers(1, &impl->lines_vbo);
  glBindBuffer(GL_ARRAY_BUFFER, impl->lines_vbo);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  glBindVertexArray(0);
  return std::unique_ptr<Renderer>(new Renderer(std::move(impl)));
}

Status Renderer::render(const Model& model, const State& state, Image& out) {
  return render(model, state, camera_pose(impl_->desc.camera, static_cast<double>(state.tick) * model.tick_dt), out);
}

Status Renderer::render(const Model& model, const State& state, const CameraPose& pose, Image& out) {
  Impl& r = *impl_;
  if (!r.context->make_current()) return internal_error("", "EGL: this renderer's context could not be made current");
  const RenderDesc& d = r.desc;
  // skinning (eq. 12) and area-weighted vertex normals
  auto t0 = Clock::now();
  if (d.organs)
    for (OrganMesh& o : r.organs) {
      const BodyModel& body = model.bodies[static_cast<std::size_t>(o.body)];
      o.moved.assign(state.position.begin() + body.first, state.position.begin() + body.first + body.count);
      skin_vertices(body.skin, body.surface.vertices, o.rest_particles, o.moved, {}, o.skinned);
      o.normals.assign(o.skinned.size(), Vec3::Zero());
      for (const auto& t : body.surface.triangles) {
        const Vec3 n = (o.skinned[t[1]] - o.skinned[t[0]]).cross(o.skinned[t[2]] - o.skinned[t[0]]);
        for (std::int32_t v : t) o.normals[static_cast<std::size_t>(v)] += n;
      }
      o.interleaved.resize(o.skinned.size() * 6);
      for (std::size_t v = 0; v < o.skinned.size(); ++v) {
        const Vec3 n = o.normals[v].normalized();
        float* f = &o.interleaved[6 * v];
        f[0] = static_cast<float>(o.skinned[v].x()), f[1] = static_cast<float>(o.skinned[v].y()), f[2] = static_cast<float>(o.skinned[v].z());
        f[3] = static_cast<float>(n.x()), f[4] = static_cast<float>(n.y()), f[5] = static_cast<float>(n.z());
      }
    }
  // debug geometry
  r.point_data.clear();
  if (d.particles == RenderDesc::kStrain) {
    const bool elastic = model.elastic.enabled && !model.elastic.neighbor_begin.empty();
    if (elastic) {
      r.displacement.resize(state.position.size());
      for (std::size_t i = 0; i < state.position.size(); ++i) r.displacement[i] = state.position[i] - model.rest_position[i];
    }
    for (std::int32_t i = 0; i < model.particle_count(); ++i) {
      double value = 0.0;  // |E| (Green strain, Frobenius) / 0.1: red at 10 % strain
      if (elastic) {
        const Mat3 F = deformation_gradient(model.elastic, r.displacement, i);
        value = (0.5 * (F.transpose() * F - Mat3::Identity())).norm() / 0.1;
      }
      const Vec3& p = state.position[i];
      r.point_data.insert(r.point_data.end(), {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()), static_cast<float>(value)});
    }
  }
  double spacing = 0;
  for (const BodyModel& b : model.bodies) spacing = std::max(spacing, b.spacing);
  r.point_size = 0.8 * spacing * 0.5 * d.height;  // a sprite 0.8 spacings across, divided by tan(fov / 2) and w
  r.line_data.clear();
  auto line = [&](const Vec3& a, const Vec3& b) {
    r.line_data.insert(r.line_data.end(), {static_cast<float>(a.x()), static_cast<float>(a.y()), static_cast<float>(a.z()),
                                           static_cast<float>(b.x()), static_cast<float>(b.y()), static_cast<float>(b.z())});
  };
  if (d.grid && model.particle_count() > 0) {
    // the occupied cells of a uniform grid of cell size h (paper Sec. 4, Fig. 4)
    double h = 0;
    for (const BodyModel& b : model.bodies) h = std::max(h, model.elastic.settings.support * b.spacing);
    std::set<std::array<std::int64_t, 3>> cells;
    for (const Vec3& p : state.position) cells.insert({static_cast<std::int64_t>(std::floor(p.x() / h)), static_cast<std::int64_t>(std::floor(p.y() / h)),
                                                       static_cast<std::int64_t>(std::floor(p.z() / h))});
    for (const auto& c : cells) {
      const Vec3 lo = h * Vec3(static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2]));
      for (int e = 0; e < 12; ++e) {  // the 12 edges of the cube
        const int axis = e / 4, a = (axis + 1) % 3, b = (axis + 2) % 3;
        Vec3 p = lo;
        p[a] += (e & 1) ? h : 0, p[b] += (e & 2) ? h : 0;
        Vec3 q = p;
        q[axis] += h;
        line(p, q);
      }
    }
  }
  const std::size_t grid_lines = r.line_data.size() / 6;
  r.grid_lines = grid_lines;
  if (d.force_arrow) {
    const double t = static_cast<double>(state.tick) * model.tick_dt;
    for (const LoadModel& l : model.loads) {
      const double factor = t < l.start ? 0.0 : (l.ramp > 0 ? std::min(1.0, (t - l.start) / l.ramp) : 1.0);
      const Vec3 f = factor * l.total_force;
      if (l.particles.empty() || !(f.norm() > 0)) continue;
      Vec3 at = Vec3::Zero();
      for (std::int32_t i : l.particles) at += state.position[i];
      at /= static_cast<double>(l.particles.size());
      const Vec3 dir = f.normalized();
      const double length = 0.03 * factor;  // 3 cm at the full force
      const Vec3 tail = at - length * dir;
      line(tail, at);
      const Vec3 side = (std::abs(dir.z()) < 0.9 ? dir.cross(Vec3::UnitZ()) : dir.cross(Vec3::UnitX())).normalized();
      line(at, at - 0.3 * length * dir + 0.15 * length * side);
      line(at, at - 0.3 * length * dir - 0.15 * length * side);
    }
    // each instrument's contact force, from its origin (the jaw pivot): 6 cm per N, at most 5 cm
    for (std::size_t t = 0; t < model.instruments.size() && t < state.tools.size(); ++t) {
      const Vec3 f = state.tools[t].contact_force;
      if (!(f.norm() > 0) || !f.allFinite()) continue;
      const Vec3 at = tool_pose(model.instruments[t], state.tools[t].controls).origin;
      const double length = std::min(0.05, 0.06 * f.norm());
      const Vec3 dir = f.normalized(), tip = at + length * dir;
      const Vec3 side = (std::abs(dir.z()) < 0.9 ? dir.cross(Vec3::UnitZ()) : dir.cross(Vec3::UnitX())).normalized();
      line(at, tip);
      line(tip, tip - 0.3 * length * dir + 0.15 * length * side);
      line(tip, tip - 0.3 * length * dir - 0.15 * length * side);
    }
  }
  // instruments at their poses (the controls the state ended its tick with)
  for (std::size_t k = 0; k < r.instruments.size(); ++k) {
    const InstrumentMesh& im = r.instruments[k];
    const InstrumentModel& tool = model.instruments[static_cast<std::size_t>(im.tool)];
    const ToolControls c = im.tool < static_cast<std::int32_t>(state.tools.size()) ? state.tools[static_cast<std::size_t>(im.tool)].controls
                                                                                     : scripted_tool_controls(tool, 0.0);
    const ToolPose p = tool_pose(tool, c);
    Mat4 m = Mat4::Identity();
    m.block<3, 3>(0, 0) = p.rotation * part_rotation(tool, im.part, p.jaw);
    m.block<3, 1>(0, 3) = p.origin;
    r.instrument_pose[k] = m;
  }
  r.skin_s = seconds_since(t0);

  auto t1 = Clock::now();
  for (OrganMesh& o : r.organs) {
    if (!d.organs) break;
    glBindBuffer(GL_ARRAY_BUFFER, o.vbo);
    glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(o.interleaved.size() * sizeof(float)), o.interleaved.data());
  }
  if (!r.point_data.empty()) {
    glBindBuffer(GL_ARRAY_BUFFER, r.points_vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(r.point_data.size() * sizeof(float)), r.point_data.data(), GL_STREAM_DRAW);
  }
  if (!r.line_data.empty()) {
    glBindBuffer(GL_ARRAY_BUFFER, r.lines_vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(r.line_data.size() * sizeof(float)), r.line_data.data(), GL_STREAM_DRAW);
  }
  r.upload_s = seconds_since(t1);
  return redraw(pose, out);
}

Status Renderer::redraw(const CameraPose& pose, Image& out) {
  Impl& r = *impl_;
  if (!r.context->make_current()) return internal_error("", "EGL: this renderer's context could not be made current");
  const RenderDesc& d = r.desc;
  const std::size_t grid_lines = r.grid_lines;
  auto t2 = Clock::now();
  glBindFramebuffer(GL_FRAMEBUFFER, r.framebuffer);
  glViewport(0, 0, d.width, d.height);
  glClearColor(0.02f, 0.01f, 0.01f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  const Mat4 vp = projection_matrix(pose.fov_rad, static_cast<double>(d.width) / d.height) * view_matrix(pose);
  if (d.organs && !r.organs.empty()) {
    glUseProgram(r.organ_program);
    set_matrix(r.organ_program, "view_projection", vp);
    set_matrix(r.organ_program, "model", Mat4::Identity());
    set_vec3(r.organ_program, "light_position", pose.light);
    set_vec3(r.organ_program, "eye_position", pose.eye);
    glUniform1f(glGetUniformLocation(r.organ_program, "light_range"), static_cast<float>(pose.light_range));
    glUniform1f(glGetUniformLocation(r.organ_program, "specular"), 0.6f);
    glUniform1f(glGetUniformLocation(r.organ_program, "shininess"), 60.0f);
    for (const OrganMesh& o : r.organs) {
      set_vec3(r.organ_program, "base_color", o.color);
      glBindVertexArray(o.vao);
      glDrawElements(GL_TRIANGLES, o.indices, GL_UNSIGNED_INT, nullptr);
    }
  }
  if (!r.instruments.empty()) {
    // brushed steel: grey, with a broader highlight than the wet tissue
    glUseProgram(r.organ_program);
    set_matrix(r.organ_program, "view_projection", vp);
    set_vec3(r.organ_program, "light_position", pose.light);
    set_vec3(r.organ_program, "eye_position", pose.eye);
    glUniform1f(glGetUniformLocation(r.organ_program, "light_range"), static_cast<float>(pose.light_range));
    glUniform1f(glGetUniformLocation(r.organ_program, "specular"), 0.8f);
    glUniform1f(glGetUniformLocation(r.organ_program, "shininess"), 25.0f);
    set_vec3(r.organ_program, "base_color", Vec3(0.55, 0.57, 0.6));
    for (std::size_t k = 0; k < r.instruments.size(); ++k) {
      set_matrix(r.organ_program, "model", r.instrument_pose[k]);
      glBindVertexArray(r.instruments[k].vao);
      glDrawElements(GL_TRIANGLES, r.instruments[k].indices, GL_UNSIGNED_INT, nullptr);
    }
    set_matrix(r.organ_program, "model", Mat4::Identity());
  }
  if (!r.point_data.empty()) {
    glEnable(GL_PROGRAM_POINT_SIZE);
    glUseProgram(r.points_program);
    set_matrix(r.points_program, "view_projection", vp);
    glUniform1f(glGetUniformLocation(r.points_program, "point_size"), static_cast<float>(r.point_size / std::tan(0.5 * pose.fov_rad)));
    glBindVertexArray(r.points_vao);
    glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(r.point_data.size() / 4));
  }
  if (!r.line_data.empty()) {
    glUseProgram(r.lines_program);
    set_matrix(r.lines_program, "view_projection", vp);
    glBindVertexArray(r.lines_vao);
    if (grid_lines) {
      set_vec3(r.lines_program, "line_color", Vec3(0.2, 0.8, 0.3));
      glDrawArrays(GL_LINES, 0, static_cast<GLsizei>(2 * grid_lines));
    }
    const std::size_t arrow = r.line_data.size() / 6 - grid_lines;
    if (arrow) {
      glDisable(GL_DEPTH_TEST);  // the force is shown even inside the organ
      set_vec3(r.lines_program, "line_color", Vec3(1.0, 0.9, 0.1));
      glDrawArrays(GL_LINES, static_cast<GLint>(2 * grid_lines), static_cast<GLsizei>(2 * arrow));
    }
  }
  glBindVertexArray(0);
  out.width = d.width, out.height = d.height;
  out.rgb.resize(static_cast<std::size_t>(d.width) * d.height * 3);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<std::uint8_t> bottom_up(out.rgb.size());
  glReadPixels(0, 0, d.width, d.height, GL_RGB, GL_UNSIGNED_BYTE, bottom_up.data());
  const std::size_t row = static_cast<std::size_t>(d.width) * 3;
  for (int y = 0; y < d.height; ++y)
    std::copy_n(bottom_up.data() + static_cast<std::size_t>(d.height - 1 - y) * row, row, out.rgb.data() + static_cast<std::size_t>(y) * row);
  r.draw_s = seconds_since(t2);
  if (const GLenum e = glGetError(); e != GL_NO_ERROR) return internal_error("", "OpenGL error " + std::to_string(e) + " while drawing a frame");
  return Ok{};
}

std::string default_shader_dir() {
  if (const char* d = std::getenv("LAPSPH_SHADER_DIR"); d && *d) return d;
#ifdef LAPSPH_BUILD_SHADER_DIR
  if (std::filesystem::is_directory(LAPSPH_BUILD_SHADER_DIR)) return LAPSPH_BUILD_SHADER_DIR;
#endif
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("shaders") : (exe.parent_path().parent_path() / "share" / "lapsph" / "shaders").string();
}

}  // namespace lapsph
