// The frame: organs skinned to their particles (eq. 12) on the CPU or in compute shaders, lit from
// the scope tip, the instruments at their poses, plus the debug views (particles coloured by strain
// or stress, the contact points, the occupied grid cells of paper Fig. 4, force arrows), drawn with
// OpenGL 4.5 core into a framebuffer object and read back. OpenGL is used here and nowhere else
// (libepoxy loads it).
#include <epoxy/gl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "gl_context.h"
#include "lapsph/engine/elastic.h"
#include "lapsph/engine/instrument.h"
#include "lapsph/render/render.h"
#include "lapsph/engine/skinning.h"

namespace lapsph {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

Expected<std::string> read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return bad_input(path, "", "missing shader file (the shader folder is set by LAPSPH_SHADER_DIR)");
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Links the program `name` from its stages in `dir`: name.vert and name.frag, or name.comp alone.
Expected<GLuint> compile(const std::string& dir, const std::string& name, bool compute = false) {
  std::vector<std::pair<std::string, GLenum>> files;
  if (compute) files = {{".comp", GL_COMPUTE_SHADER}};
  else files = {{".vert", GL_VERTEX_SHADER}, {".frag", GL_FRAGMENT_SHADER}};
  std::vector<GLuint> stages;
  auto release = [&] {
    for (GLuint st : stages) glDeleteShader(st);
  };
  for (const auto& [ext, kind] : files) {
    const std::string path = (std::filesystem::path(dir) / (name + ext)).string();
    auto text = read_text(path);
    if (!text) return release(), text.error();
    stages.push_back(glCreateShader(kind));
    const char* src = text->c_str();
    glShaderSource(stages.back(), 1, &src, nullptr);
    glCompileShader(stages.back());
    GLint ok = 0;
    glGetShaderiv(stages.back(), GL_COMPILE_STATUS, &ok);
    if (!ok) {
      char log[2048];
      glGetShaderInfoLog(stages.back(), sizeof log, nullptr, log);
      release();
      return bad_input(path, "", std::string("the shader does not compile: ") + log);
    }
  }
  const GLuint program = glCreateProgram();
  for (GLuint st : stages) glAttachShader(program, st);
  glLinkProgram(program);
  release();
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetProgramInfoLog(program, sizeof log, nullptr, log);
    glDeleteProgram(program);
    return bad_input((std::filesystem::path(dir) / name).string(), "", std::string("the shaders do not link: ") + log);
  }
  return program;
}

struct OrganMesh {
  std::int32_t body = 0;
  GLuint vao = 0, vbo = 0, ebo = 0;  // vbo: position and normal per vertex (6 floats)
  GLsizei indices = 0;
  Vec3 color = Vec3::Ones();
  std::vector<Vec3> rest_particles, moved, skinned, normals, displacement_scratch;
  std::vector<Mat3> deformation;   // order-1 skinning: each particle's F this frame
  std::vector<float> interleaved;  // position, normal
  // GPU skinning: the skin weights, rest vertices and vertex-triangle adjacency as shader storage;
  // only each particle's affine map (12 floats) is uploaded per frame
  GLuint rest_ssbo = 0, begin_ssbo = 0, particle_ssbo = 0, weight_ssbo = 0, affine_ssbo = 0, tri_begin_ssbo = 0, tri_list_ssbo = 0;
  std::vector<float> affine;
};

// Each particle's F for order-1 skinning (none for order 0, eq. 12).
void skinning_maps(const Model& model, std::int32_t body, const State& state, int order, OrganMesh& o) {
  if (order == 1) skinning_deformation(model, body, state.position, o.displacement_scratch, o.deformation);
  else o.deformation.clear();
}

// CPU skinning (order 1, or eq. 12) and area-weighted vertex normals, interleaved for upload.
void skin_on_cpu(const BodyModel& body, const BodyInfo& info, const State& state, OrganMesh& o) {
  const TriangleMesh& surface = info.drawn_surface();  // the frame's level of detail
  const SkinWeights& skin = info.drawn_skin();
  o.moved.assign(state.position.begin() + body.first, state.position.begin() + body.first + body.count);
  skin_vertices(skin, surface.vertices, o.rest_particles, o.moved, o.deformation, o.skinned);
  o.normals.assign(o.skinned.size(), Vec3::Zero());
  for (const auto& t : surface.triangles) {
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

template <typename T>
GLuint storage_buffer(const std::vector<T>& data, GLenum usage = GL_STATIC_DRAW) {
  GLuint b = 0;
  glGenBuffers(1, &b);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, b);
  // never zero-sized: a body with no weights still binds a valid buffer
  glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(std::max<std::size_t>(1, data.size()) * sizeof(T)), data.empty() ? nullptr : data.data(), usage);
  return b;
}

// The storage the skinning shaders read (see shaders/skin.comp and shaders/normals.comp).
void upload_skin_storage(const BodyModel& body, const BodyInfo& info, OrganMesh& o) {
  const TriangleMesh& surface = info.drawn_surface();  // the frame's level of detail
  const SkinWeights& skin = info.drawn_skin();
  const std::size_t n = surface.vertices.size();
  std::vector<float> rest(4 * n);
  for (std::size_t v = 0; v < n; ++v)
    for (int k = 0; k < 3; ++k) rest[4 * v + static_cast<std::size_t>(k)] = static_cast<float>(surface.vertices[v][k]);
  std::vector<std::uint32_t> begin(skin.begin.begin(), skin.begin.end()), particle(skin.particle.begin(), skin.particle.end());
  std::vector<float> weight(skin.weight.begin(), skin.weight.end());
  // each vertex's triangles, in ascending order (the CPU path's summation order)
  std::vector<std::uint32_t> tri_begin(n + 1, 0), tri_list(3 * surface.triangles.size());
  for (const auto& t : surface.triangles)
    for (std::int32_t v : t) ++tri_begin[static_cast<std::size_t>(v) + 1];
  for (std::size_t v = 0; v < n; ++v) tri_begin[v + 1] += tri_begin[v];
  std::vector<std::uint32_t> fill(tri_begin.begin(), tri_begin.end() - 1);
  for (std::size_t t = 0; t < surface.triangles.size(); ++t)
    for (std::int32_t v : surface.triangles[t]) tri_list[fill[static_cast<std::size_t>(v)]++] = static_cast<std::uint32_t>(t);
  o.rest_ssbo = storage_buffer(rest), o.begin_ssbo = storage_buffer(begin), o.particle_ssbo = storage_buffer(particle);
  o.weight_ssbo = storage_buffer(weight), o.tri_begin_ssbo = storage_buffer(tri_begin), o.tri_list_ssbo = storage_buffer(tri_list);
  o.affine.assign(12 * static_cast<std::size_t>(body.count), 0.0f);
  o.affine_ssbo = storage_buffer(o.affine, GL_STREAM_DRAW);
}

// GPU skinning, CPU side: each particle's affine map x_v = X_v + A_j X_v + a_j, with A_j = F_j - I
// and a_j = u_j - A_j X_j (order 1; A_j = 0 for eq. 12), as three rows (A_j row k | a_j,k), in double
// and then to float.
void affine_for_gpu(const BodyModel& body, const State& state, OrganMesh& o) {
  for (std::int32_t j = 0; j < body.count; ++j) {
    const auto jj = static_cast<std::size_t>(j);
    const Vec3 u = state.position[static_cast<std::size_t>(body.first + j)] - o.rest_particles[jj];
    const Mat3 A = o.deformation.empty() ? Mat3::Zero() : Mat3(o.deformation[jj] - Mat3::Identity());
    const Vec3 a = u - A * o.rest_particles[jj];
    float* f = &o.affine[12 * jj];
    for (int k = 0; k < 3; ++k)
      f[4 * k] = static_cast<float>(A(k, 0)), f[4 * k + 1] = static_cast<float>(A(k, 1)), f[4 * k + 2] = static_cast<float>(A(k, 2)),
      f[4 * k + 3] = static_cast<float>(a[k]);
  }
}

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
  GLuint skin_program = 0, normals_program = 0;  // GPU skinning (render.skinning = "gpu")
  std::vector<OrganMesh> organs;
  std::vector<InstrumentMesh> instruments;
  std::vector<Mat4> instrument_pose;  // (instruments) each part's model matrix, from the last render
  std::int32_t scope_tool = -1;       // the instrument that carries the camera, or -1
  GLuint points_vao = 0, points_vbo = 0, lines_vao = 0, lines_vbo = 0;
  std::vector<float> point_data, line_data;
  std::size_t grid_lines = 0;  // line_data: the grid's lines first, then the arrows'
  std::size_t sprite_points = 0;  // point_data: the strain or stress sprites first, then the contact points
  double point_size = 0;       // sprite pixels at 1 m
  std::vector<Vec3> displacement;
  double skin_s = 0, upload_s = 0, draw_s = 0;

  ~Impl() {
    if (!context || !context->make_current()) return;
    for (InstrumentMesh& i : instruments) glDeleteBuffers(1, &i.vbo), glDeleteBuffers(1, &i.ebo), glDeleteVertexArrays(1, &i.vao);
    for (OrganMesh& o : organs) {
      for (GLuint* b : {&o.vbo, &o.ebo, &o.rest_ssbo, &o.begin_ssbo, &o.particle_ssbo, &o.weight_ssbo, &o.affine_ssbo, &o.tri_begin_ssbo, &o.tri_list_ssbo})
        if (*b) glDeleteBuffers(1, b);
      glDeleteVertexArrays(1, &o.vao);
    }
    if (skin_program) glDeleteProgram(skin_program), glDeleteProgram(normals_program);
    glDeleteBuffers(1, &points_vbo), glDeleteVertexArrays(1, &points_vao);
    glDeleteBuffers(1, &lines_vbo), glDeleteVertexArrays(1, &lines_vao);
    glDeleteProgram(organ_program), glDeleteProgram(points_program), glDeleteProgram(lines_program);
    glDeleteRenderbuffers(1, &color), glDeleteRenderbuffers(1, &depth), glDeleteFramebuffers(1, &framebuffer);
  }
};

namespace {

// The debug views and the per-frame work of Renderer::render, one function each.

void add_line(std::vector<float>& lines, const Vec3& a, const Vec3& b) {
  lines.insert(lines.end(), {static_cast<float>(a.x()), static_cast<float>(a.y()), static_cast<float>(a.z()),
                             static_cast<float>(b.x()), static_cast<float>(b.y()), static_cast<float>(b.z())});
}

// The 12 edges of the cube at `lo` with edge h.
void add_cube(std::vector<float>& lines, const Vec3& lo, double h) {
  for (int e = 0; e < 12; ++e) {
    const int axis = e / 4, a = (axis + 1) % 3, b = (axis + 2) % 3;
    Vec3 p = lo;
    p[a] += (e & 1) ? h : 0, p[b] += (e & 2) ? h : 0;
    Vec3 q = p;
    q[axis] += h;
    add_line(lines, p, q);
  }
}

// Skinning (eq. 12) and area-weighted vertex normals on the CPU, or the displacements for the GPU passes.
void skin_organs(Renderer::Impl& r, const BuiltScene& scene, const State& state, bool gpu_skinning) {
  for (OrganMesh& o : r.organs) {
    const BodyModel& body = scene.model.bodies[static_cast<std::size_t>(o.body)];
    skinning_maps(scene.model, o.body, state, r.desc.skinning_order, o);
    if (gpu_skinning) affine_for_gpu(body, state, o);
    else skin_on_cpu(body, scene.config.bodies[static_cast<std::size_t>(o.body)], state, o);
  }
}

// Strain or stress sprites: one point per particle with its value on the colour map (1 = red).
void particle_sprites(Renderer::Impl& r, const Model& model, const State& state, const RenderDesc& d) {
  const bool elastic = model.elastic.enabled && !model.elastic.neighbor_begin.empty();
  if (elastic) {
    r.displacement.resize(state.position.size());
    for (std::size_t i = 0; i < state.position.size(); ++i) r.displacement[i] = state.position[i] - model.rest_position[i];
  }
  for (std::int32_t i = 0; i < model.particle_count(); ++i) {
    double value = 0.0;  // on the colour map, 1 (red) at the scale's maximum
    if (elastic) {
      const Mat3 F = deformation_gradient(model.elastic, r.displacement, i);
      if (d.particles == RenderDesc::kStrain) {
        value = (0.5 * (F.transpose() * F - Mat3::Identity())).norm() / 0.1;  // |E| (Green, Frobenius): red at 10 %
      } else {
        // von Mises of the Cauchy stress sigma = F S F^T / J (S from eqs. 8-10): red at 10 % of the body's E
        const std::size_t body = static_cast<std::size_t>(model.body_of[static_cast<std::size_t>(i)]);
        const MaterialLaw& law = model.elastic.laws[static_cast<std::size_t>(model.elastic.material_of_body[body])];
        const double J = F.determinant();
        if (J > 0) {
          const Mat3 sigma = F * second_piola_stress(law, F, model.elastic.settings.strain) * F.transpose() / J;
          const Mat3 deviator = sigma - sigma.trace() / 3.0 * Mat3::Identity();
          value = std::sqrt(1.5 * deviator.squaredNorm()) / (0.1 * model.elastic.youngs_modulus[body]);
        } else {
          value = 1.0;  // inverted: shown at the top of the scale
        }
      }
      if (!std::isfinite(value)) value = 1.0;
    }
    const Vec3& p = state.position[i];
    r.point_data.insert(r.point_data.end(), {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()), static_cast<float>(value)});
  }
}

// The organ particles an instrument touched in the tick's last substep, drawn through everything.
void contact_points(Renderer::Impl& r, const TickFindings& found) {
  for (const Vec3& p : found.contact_points)
    r.point_data.insert(r.point_data.end(), {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()), 0.0f});
}

// The occupied cells of the contact grid (paper Fig. 4), or of a support-sized grid without one.
void grid_cells(Renderer::Impl& r, const Model& model, const State& state, const RenderDesc& d, const TickFindings& found) {
  const SpatialGrid* contact_grid = found.contact_grid;
  if (d.grid && contact_grid && contact_grid->start.size() > static_cast<std::size_t>(contact_grid->cells())) {
    // the occupied cells of the contact grid the last substep searched (paper Sec. 4, Fig. 4)
    const SpatialGrid& g = *contact_grid;
    for (std::int64_t c = 0; c < g.cells(); ++c) {
      if (g.start[static_cast<std::size_t>(c) + 1] == g.start[static_cast<std::size_t>(c)]) continue;
      const std::int64_t x = c % g.dims[0], y = (c / g.dims[0]) % g.dims[1], z = c / (static_cast<std::int64_t>(g.dims[0]) * g.dims[1]);
      add_cube(r.line_data, g.lo + g.cell * Vec3(static_cast<double>(x), static_cast<double>(y), static_cast<double>(z)), g.cell);
    }
  } else if (d.grid && model.particle_count() > 0) {
    // no contact grid in this scene: the occupied cells of a uniform grid of cell size h
    double h = 0;
    for (const BodyModel& b : model.bodies) h = std::max(h, model.elastic.settings.support * b.spacing);
    std::set<std::array<std::int64_t, 3>> cells;
    for (const Vec3& p : state.position) cells.insert({static_cast<std::int64_t>(std::floor(p.x() / h)), static_cast<std::int64_t>(std::floor(p.y() / h)),
                                                       static_cast<std::int64_t>(std::floor(p.z() / h))});
    for (const auto& c : cells) add_cube(r.line_data, h * Vec3(static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])), h);
  }
}

// Each load's force at its particles' centre, and each instrument's contact force at its origin.
void force_arrows(Renderer::Impl& r, const Model& model, const State& state) {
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
    add_line(r.line_data, tail, at);
    const Vec3 side = (std::abs(dir.z()) < 0.9 ? dir.cross(Vec3::UnitZ()) : dir.cross(Vec3::UnitX())).normalized();
    add_line(r.line_data, at, at - 0.3 * length * dir + 0.15 * length * side);
    add_line(r.line_data, at, at - 0.3 * length * dir - 0.15 * length * side);
  }
  // each instrument's contact force, from its origin (the jaw pivot): 6 cm per N, at most 5 cm
  for (std::size_t t = 0; t < model.instruments.size() && t < state.tools.size(); ++t) {
    const Vec3 f = state.tools[t].contact_force;
    if (!(f.norm() > 0) || !f.allFinite()) continue;
    const Vec3 at = tool_pose(model.instruments[t], state.tools[t].controls).origin;
    const double length = std::min(0.05, 0.06 * f.norm());
    const Vec3 dir = f.normalized(), tip = at + length * dir;
    const Vec3 side = (std::abs(dir.z()) < 0.9 ? dir.cross(Vec3::UnitZ()) : dir.cross(Vec3::UnitX())).normalized();
    add_line(r.line_data, at, tip);
    add_line(r.line_data, tip, tip - 0.3 * length * dir + 0.15 * length * side);
    add_line(r.line_data, tip, tip - 0.3 * length * dir - 0.15 * length * side);
  }
}

// Each instrument part's model matrix at the controls the state ended its tick with.
void instrument_poses(Renderer::Impl& r, const Model& model, const State& state) {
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
}

// The vertex data up to OpenGL; with GPU skinning, the two compute passes. Returns the seconds
// the passes took.
double upload(Renderer::Impl& r, const BuiltScene& scene, const RenderDesc& d, bool gpu_skinning) {
  double dispatch_s = 0;  // GPU skinning: the displacements' upload and the compute passes
  for (OrganMesh& o : r.organs) {
    if (!d.organs) break;
    if (!gpu_skinning) {
      glBindBuffer(GL_ARRAY_BUFFER, o.vbo);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(o.interleaved.size() * sizeof(float)), o.interleaved.data(), GL_STREAM_DRAW);
      continue;
    }
    // GPU skinning: the affine maps up, then one pass for positions and one for normals, which
    // write the vertex buffer the draw reads
    const auto t_dispatch = Clock::now();
    const auto vertices = static_cast<GLuint>(scene.config.bodies[static_cast<std::size_t>(o.body)].drawn_surface().vertices.size());
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, o.affine_ssbo);
    glBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(o.affine.size() * sizeof(float)), o.affine.data());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, o.vbo);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, o.rest_ssbo);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, o.begin_ssbo);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 3, o.particle_ssbo);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 4, o.weight_ssbo);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 5, o.affine_ssbo);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 6, o.ebo);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 7, o.tri_begin_ssbo);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 8, o.tri_list_ssbo);
    const GLuint groups = (vertices + 63) / 64;  // local size 64
    glUseProgram(r.skin_program);
    glUniform1ui(glGetUniformLocation(r.skin_program, "vertex_count"), vertices);
    glDispatchCompute(groups, 1, 1);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
    glUseProgram(r.normals_program);
    glUniform1ui(glGetUniformLocation(r.normals_program, "vertex_count"), vertices);
    glDispatchCompute(groups, 1, 1);
    dispatch_s += seconds_since(t_dispatch);
  }
  if (gpu_skinning) glMemoryBarrier(GL_VERTEX_ATTRIB_ARRAY_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT);
  if (!r.point_data.empty()) {
    glBindBuffer(GL_ARRAY_BUFFER, r.points_vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(r.point_data.size() * sizeof(float)), r.point_data.data(), GL_STREAM_DRAW);
  }
  if (!r.line_data.empty()) {
    glBindBuffer(GL_ARRAY_BUFFER, r.lines_vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(r.line_data.size() * sizeof(float)), r.line_data.data(), GL_STREAM_DRAW);
  }
  return dispatch_s;
}

}  // namespace

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::~Renderer() = default;
void Renderer::release_thread() {
  if (impl_->context) impl_->context->release_current();
}
const std::string& Renderer::gl_renderer() const { return impl_->renderer; }
const std::string& Renderer::gl_version() const { return impl_->version; }
double Renderer::last_skin_seconds() const { return impl_->skin_s; }
double Renderer::last_upload_seconds() const { return impl_->upload_s; }
double Renderer::last_draw_seconds() const { return impl_->draw_s; }

Expected<std::unique_ptr<Renderer>> Renderer::create(const BuiltScene& scene, const RenderDesc& desc, const std::string& shader_dir) {
  const Model& model = scene.model;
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
  const bool gpu_skinning = desc.skinning == RenderDesc::kGpuSkinning;
  if (gpu_skinning)
    for (auto [name, program] : {std::pair{"skin", &impl->skin_program}, {"normals", &impl->normals_program}}) {
      auto p = compile(shader_dir, name, true);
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
    const BodyInfo& info = scene.config.bodies[b];
    if (info.drawn_surface().triangles.empty()) continue;
    OrganMesh o;
    o.body = static_cast<std::int32_t>(b);
    o.color = info.color;
    o.rest_particles.assign(model.rest_position.begin() + body.first, model.rest_position.begin() + body.first + body.count);
    glGenVertexArrays(1, &o.vao);
    glBindVertexArray(o.vao);
    glGenBuffers(1, &o.vbo);
    glBindBuffer(GL_ARRAY_BUFFER, o.vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(info.drawn_surface().vertices.size() * 6 * sizeof(float)), nullptr, GL_STREAM_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
    std::vector<std::uint32_t> index;
    for (const auto& t : info.drawn_surface().triangles)
      for (std::int32_t v : t) index.push_back(static_cast<std::uint32_t>(v));
    glGenBuffers(1, &o.ebo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, o.ebo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(index.size() * sizeof(std::uint32_t)), index.data(), GL_STATIC_DRAW);
    o.indices = static_cast<GLsizei>(index.size());
    if (gpu_skinning) upload_skin_storage(body, info, o);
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

Status Renderer::render(const BuiltScene& scene, const State& state, Image& out, const TickFindings& found) {
  return render(scene, state, camera_pose(viewing_camera(impl_->desc), scene.model, state), out, found);
}

Status Renderer::render(const BuiltScene& scene, const State& state, const CameraPose& pose, Image& out, const TickFindings& found) {
  const Model& model = scene.model;
  Impl& r = *impl_;
  if (!r.context->make_current()) return internal_error("", "EGL: this renderer's context could not be made current");
  const RenderDesc& d = r.desc;
  // skinning (eq. 12) and area-weighted vertex normals: here on the CPU, or on the GPU at upload
  const bool gpu_skinning = d.skinning == RenderDesc::kGpuSkinning;
  auto t0 = Clock::now();
  if (d.organs) skin_organs(r, scene, state, gpu_skinning);
  // debug geometry: point_data holds the strain or stress sprites first, then the contacts
  r.point_data.clear();
  if (d.particles != RenderDesc::kNone) particle_sprites(r, model, state, d);
  r.sprite_points = r.point_data.size() / 4;
  if (d.contacts) contact_points(r, found);
  double spacing = 0;
  for (const BodyModel& b : model.bodies) spacing = std::max(spacing, b.spacing);
  r.point_size = 0.8 * spacing * 0.5 * d.height;  // a sprite 0.8 spacings across, divided by tan(fov / 2) and w
  // line_data holds the grid's lines first, then the arrows'
  r.line_data.clear();
  if (d.grid) grid_cells(r, model, state, d, found);
  r.grid_lines = r.line_data.size() / 6;
  if (d.force_arrow) force_arrows(r, model, state);
  instrument_poses(r, model, state);
  r.scope_tool = scope_instrument(viewing_camera(d), model);
  r.skin_s = seconds_since(t0);

  auto t1 = Clock::now();
  const double dispatch_s = upload(r, scene, d, gpu_skinning);
  // GPU skinning counts as skinning (on llvmpipe the passes run at dispatch; on a GPU they overlap)
  r.upload_s = seconds_since(t1) - dispatch_s;
  r.skin_s += dispatch_s;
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
      if (r.instruments[k].tool == r.scope_tool) continue;  // the scope is not in its own view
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
    const float size = static_cast<float>(r.point_size / std::tan(0.5 * pose.fov_rad));
    glUniform1f(glGetUniformLocation(r.points_program, "point_size"), size);
    glUniform4f(glGetUniformLocation(r.points_program, "flat_color"), 0, 0, 0, 0);  // the colour map (strain or stress)
    glBindVertexArray(r.points_vao);
    glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(r.sprite_points));
    if (const std::size_t contacts = r.point_data.size() / 4 - r.sprite_points) {
      // contact points in cyan, through the instrument that hides them
      glDisable(GL_DEPTH_TEST);
      glUniform1f(glGetUniformLocation(r.points_program, "point_size"), size);
      glUniform4f(glGetUniformLocation(r.points_program, "flat_color"), 0.1f, 0.95f, 0.95f, 1.0f);
      glDrawArrays(GL_POINTS, static_cast<GLint>(r.sprite_points), static_cast<GLsizei>(contacts));
      glEnable(GL_DEPTH_TEST);
    }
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

Status Renderer::read_surface(std::size_t organ, std::vector<Vec3>& positions, std::vector<Vec3>& normals) const {
  const Impl& r = *impl_;
  if (organ >= r.organs.size()) return internal_error("", "read_surface: no drawn surface " + std::to_string(organ));
  if (!r.context->make_current()) return internal_error("", "EGL: this renderer's context could not be made current");
  const OrganMesh& o = r.organs[organ];
  GLint bytes = 0;
  glBindBuffer(GL_ARRAY_BUFFER, o.vbo);
  glGetBufferParameteriv(GL_ARRAY_BUFFER, GL_BUFFER_SIZE, &bytes);
  std::vector<float> data(static_cast<std::size_t>(bytes) / sizeof(float));
  glGetBufferSubData(GL_ARRAY_BUFFER, 0, bytes, data.data());
  positions.resize(data.size() / 6), normals.resize(data.size() / 6);
  for (std::size_t v = 0; v < positions.size(); ++v) {
    positions[v] = Vec3(data[6 * v], data[6 * v + 1], data[6 * v + 2]);
    normals[v] = Vec3(data[6 * v + 3], data[6 * v + 4], data[6 * v + 5]);
  }
  if (const GLenum e = glGetError(); e != GL_NO_ERROR) return internal_error("", "OpenGL error " + std::to_string(e) + " while reading a surface back");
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
