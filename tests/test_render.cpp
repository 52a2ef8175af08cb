// Headless rendering: the EGL context starts without a display (llvmpipe on a machine without a
// GPU), frames are deterministic, the laparoscope keeps its shaft through the trocar, image
// comparison measures what it says, and bad render settings are refused.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <unistd.h>

#include "lapsph/app/output.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/render/image.h"
#include "lapsph/render/render.h"
#include "lapsph/engine/skinning.h"
#include "lapsph/engine/rigid.h"
#include "lapsph/engine/step.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

const std::string kSceneDir = std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes";

// triangles: render.triangles (0 draws the display surfaces as prepared, whatever the frame)
Expected<BuiltScene> build(const std::string& scene_file, int width, int height, SceneDesc* out = nullptr,
                           long long triangles = RenderDesc::kAutoTriangles) {
  auto scene = load_scene(scene_file);
  if (!scene) return scene.error();
  scene->render.width = width, scene->render.height = height;
  scene->render.triangles = triangles;
  if (out) *out = *scene;
  return build_scene(*scene);
}


}  // namespace

// The frame writer asks the output thread for the contact grid only when its frames draw it
// (render.grid): otherwise a frame's snapshot leaves the grid out (test_realtime checks the copy).
TEST(Render, TheFrameWriterAsksForTheContactGridOnlyWhenItDrawsIt) {
  const fs::path dir = fs::temp_directory_path() / ("lapsph-frame-writer-" + std::to_string(::getpid()));
  for (const bool grid : {false, true}) {
    auto scene = load_scene(kSceneDir + "/default.json");
    ASSERT_TRUE(scene) << scene.error().what();
    scene->render.width = 64, scene->render.height = 48, scene->render.grid = grid;
    auto m = build_scene(*scene);
    ASSERT_TRUE(m) << m.error().what();
    auto r = Renderer::create(*m, m->config.render, default_shader_dir());
    ASSERT_TRUE(r) << r.error().what();
    RenderInfo info;
    auto w = FrameWriter::open(*m, dir.string(), **r, info);
    ASSERT_TRUE(w) << w.error().what();
    EXPECT_EQ((*w)->reads_contact_grid(), grid) << "render.grid " << grid;
  }
  fs::remove_all(dir);
}

// Determinism of the renderer: the same frame twice, bit for bit (a property, not a snapshot).
TEST(Render, HeadlessContextDrawsTheDefaultSceneDeterministically) {
  setenv("LP_NATIVE_VECTOR_WIDTH", "256", 1);  // llvmpipe's SIMD width, pinned as for the goldens
  auto m = build(kSceneDir + "/default.json", 160, 120);
  ASSERT_TRUE(m) << m.error().what();
  auto r = Renderer::create(*m, m->config.render, default_shader_dir());
  ASSERT_TRUE(r) << r.error().what();
  std::printf("  renderer: %s, %s\n", (*r)->gl_renderer().c_str(), (*r)->gl_version().c_str());
  EXPECT_NE((*r)->gl_version().find("4."), std::string::npos) << "an OpenGL 4.x core context";
  State state;
  state.position = m->model.rest_position;
  state.velocity.assign(state.position.size(), Vec3::Zero());
  Image a, b;
  ASSERT_TRUE((*r)->render(*m, state, a));
  ASSERT_TRUE((*r)->render(*m, state, b));
  EXPECT_EQ(a.width, 160);
  EXPECT_EQ(a.rgb.size(), 160u * 120u * 3u);
  EXPECT_EQ(a.rgb, b.rgb) << "the same state renders to the same pixels";
  // the organs are in view: a good part of the frame is lit, and reddish
  long lit = 0, red = 0;
  for (std::size_t p = 0; p < a.rgb.size(); p += 3) {
    lit += a.rgb[p] > 30;
    red += a.rgb[p] > a.rgb[p + 1] + 10;
  }
  EXPECT_GT(lit, 160 * 120 / 5) << "the liver fills part of the view";
  EXPECT_GT(red, lit / 2) << "tissue is drawn in its organ colour";
  // a displaced state renders differently (the skinning follows the particles)
  State moved = state;
  for (Vec3& p : moved.position) p += Vec3(0.01, 0, 0);
  Image c;
  ASSERT_TRUE((*r)->render(*m, moved, c));
  EXPECT_NE(c.rgb, a.rgb);
  // a second renderer (a fresh context) draws the same pixels
  auto r2 = Renderer::create(*m, m->config.render, default_shader_dir());
  ASSERT_TRUE(r2);
  Image d;
  ASSERT_TRUE((*r2)->render(*m, state, d));
  EXPECT_EQ(d.rgb, a.rgb);
}

// GPU skinning (compute shaders) draws the surface the CPU path draws. The skinned vertices read back
// from the vertex buffer match eq. 12 evaluated in double to 2 um: the GPU sums about 15 weighted
// float displacements and adds a float rest position near 0.4 m, whose spacing is 3e-8 m, so a few
// tens of ulps is the most rounding can explain, while a wrong weight or particle moves a vertex by
// up to the 5 mm displacement field. Normals agree to 1e-3 rad. Pixels may differ only where an
// edge crosses a pixel centre by rounding: under 1 % of them, PSNR over 40 dB.
TEST(Render, GpuSkinningMatchesTheCpuPath) {
  setenv("LP_NATIVE_VECTOR_WIDTH", "256", 1);
  auto m = build(kSceneDir + "/default.json", 160, 120, nullptr, 0);  // every prepared vertex
  ASSERT_TRUE(m) << m.error().what();
  State state;
  state.position = m->model.rest_position;
  for (std::size_t i = 0; i < state.position.size(); ++i)  // a smooth field of up to 5 mm
    state.position[i] += 0.005 * Vec3(std::sin(30.0 * m->model.rest_position[i].y()), 0.5 * std::cos(20.0 * m->model.rest_position[i].x()), std::sin(25.0 * m->model.rest_position[i].z()));
  state.velocity.assign(state.position.size(), Vec3::Zero());
  RenderDesc gpu_desc = m->config.render;
  gpu_desc.skinning = RenderDesc::kGpuSkinning;
  auto cpu = Renderer::create(*m, m->config.render, default_shader_dir());
  auto gpu = Renderer::create(*m, gpu_desc, default_shader_dir());
  ASSERT_TRUE(cpu) << cpu.error().what();
  ASSERT_TRUE(gpu) << gpu.error().what();
  Image a, b, b2;
  ASSERT_TRUE((*cpu)->render(*m, state, a));
  ASSERT_TRUE((*gpu)->render(*m, state, b));
  ASSERT_TRUE((*gpu)->render(*m, state, b2));
  EXPECT_EQ(b.rgb, b2.rgb) << "GPU skinning is deterministic too";
  std::size_t organ = 0;
  for (std::size_t k = 0; k < m->model.bodies.size(); ++k) {
    const BodyModel& body = m->model.bodies[k];
    const BodyInfo& info = m->config.bodies[k];
    if (info.surface.triangles.empty()) continue;
    const std::vector<Vec3> rest(m->model.rest_position.begin() + body.first, m->model.rest_position.begin() + body.first + body.count);
    const std::vector<Vec3> moved(state.position.begin() + body.first, state.position.begin() + body.first + body.count);
    std::vector<Vec3> exact, cpu_x, cpu_n, gpu_x, gpu_n;
    std::vector<Vec3> scratch;
    std::vector<Mat3> F;
    skinning_deformation(m->model, static_cast<std::int32_t>(k), state.position, scratch, F);
    skin_vertices(info.skin, info.surface.vertices, rest, moved, F, exact);
    ASSERT_TRUE((*cpu)->read_surface(organ, cpu_x, cpu_n));
    ASSERT_TRUE((*gpu)->read_surface(organ, gpu_x, gpu_n));
    ++organ;
    ASSERT_EQ(gpu_x.size(), exact.size());
    double worst = 0, worst_angle = 0, moved_most = 0;
    for (std::size_t v = 0; v < exact.size(); ++v) {
      worst = std::max(worst, (gpu_x[v] - exact[v]).norm());
      moved_most = std::max(moved_most, (exact[v] - info.surface.vertices[v]).norm());
      // a vertex whose triangles' areas cancel has no normal: exactly zero in double, rounding
      // noise in float (decimation once left such a two-triangle pillow on the binary kidney)
      if (cpu_n[v].norm() < 0.5) continue;
      const double ang = std::acos(std::clamp(gpu_n[v].normalized().dot(cpu_n[v].normalized()), -1.0, 1.0));
      worst_angle = std::max(worst_angle, ang);
    }
    EXPECT_GT(moved_most, 2e-3) << "the field moves the surface, so skinning is tested";
    EXPECT_LT(worst, 2e-6) << body.name << ": GPU-skinned vertices against order-1 skinning in double";
    EXPECT_LT(worst_angle, 1e-3) << body.name << ": GPU normals against the CPU's";
  }
  EXPECT_GT(organ, 0u);
  auto diff = compare_images(a, b);
  ASSERT_TRUE(diff);
  std::printf("  CPU vs GPU skinning: %.4f %% of pixels differ, PSNR %.1f dB\n", 100 * diff->fraction_differing, diff->psnr_db);
  EXPECT_LT(diff->fraction_differing, 0.01);
  EXPECT_GT(diff->psnr_db, 40.0);
}

// The laparoscope pivots about its trocar: at every scripted pose the shaft passes through the port,
// the tip is `insertion` from it, and the view leaves the shaft at the optic's angle.
TEST(Render, LaparoscopeShaftAlwaysPassesThroughTheTrocar) {
  CameraDesc c;
  c.kind = CameraDesc::kLaparoscope;
  c.trocar = Vec3(0.05, 0.4, 0.35);
  c.direction = Vec3(0, -1, 0.3).normalized();
  c.up = Vec3(0, 0, 1);
  c.keyframes = {{0.0, 0.04, 0.0, 0.0, 0.0}, {1.0, 0.09, 0.3, -0.4, 1.0}};
  for (double optic : {0.0, 30.0}) {
    c.optic_deg = optic;
    for (double t : {-1.0, 0.0, 0.25, 0.5, 1.0, 2.0}) {
      const CameraPose p = camera_pose(c, t);
      const double s = std::clamp(t, 0.0, 1.0);
      const double insertion = 0.04 + s * 0.05;
      EXPECT_NEAR((p.eye - c.trocar).norm(), insertion, 1e-12) << t;
      EXPECT_NEAR((p.eye - c.trocar).normalized().dot(p.shaft), 1.0, 1e-12) << "the tip lies on the shaft line through the trocar";
      EXPECT_NEAR(std::acos(std::clamp(p.forward.dot(p.shaft), -1.0, 1.0)) * 180 / M_PI, optic, 1e-9) << "the optic's angle";
      EXPECT_NEAR(p.forward.dot(p.up), 0.0, 1e-12);
      EXPECT_NEAR(p.up.norm(), 1.0, 1e-12);
      EXPECT_EQ(p.light, p.eye) << "the light sits at the scope tip";
    }
  }
  // pivot angles move the shaft by that angle about the trocar
  c.keyframes = {{0.0, 0.05, 0.2, 0.0, 0.0}};
  const CameraPose p = camera_pose(c, 0.0);
  EXPECT_NEAR(std::acos(p.shaft.dot(c.direction)), 0.2, 1e-12);
  // the view matrix puts the eye at the origin looking down -z
  const Mat4 v = view_matrix(p);
  EXPECT_TRUE((v * Eigen::Vector4d(p.eye.x(), p.eye.y(), p.eye.z(), 1)).head<3>().isZero(1e-12));
  const Vec3 ahead = p.eye + 0.1 * p.forward;
  EXPECT_TRUE((v * Eigen::Vector4d(ahead.x(), ahead.y(), ahead.z(), 1)).head<3>().isApprox(Vec3(0, 0, -0.1), 1e-12));
}

TEST(Render, CompareMeasuresDifferences) {
  Image a;
  a.width = 64, a.height = 48;
  a.rgb.resize(64 * 48 * 3);
  for (std::size_t i = 0; i < a.rgb.size(); ++i) a.rgb[i] = static_cast<std::uint8_t>((i * 7) % 251);
  auto same = compare_images(a, a);
  ASSERT_TRUE(same);
  EXPECT_EQ(same->max_abs, 0);
  EXPECT_EQ(same->fraction_differing, 0.0);
  EXPECT_TRUE(std::isinf(same->psnr_db));
  EXPECT_NEAR(same->ssim, 1.0, 1e-12);
  Image b = a;
  for (int px = 0; px < 64 * 48 / 4; ++px) b.rgb[3 * static_cast<std::size_t>(px)] = static_cast<std::uint8_t>(std::min(255, a.rgb[3 * static_cast<std::size_t>(px)] + 10));
  auto d = compare_images(a, b, 0);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->max_abs, 10);
  EXPECT_GT(d->fraction_differing, 0.2);
  EXPECT_LE(d->fraction_differing, 0.25);
  EXPECT_EQ(compare_images(a, b, 10)->fraction_differing, 0.0) << "differences up to the threshold count as equal";
  // PSNR from its definition: 10 log10(255^2 / MSE)
  double mse = 0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) mse += std::pow(double(a.rgb[i]) - double(b.rgb[i]), 2);
  mse /= static_cast<double>(a.rgb.size());
  EXPECT_NEAR(d->psnr_db, 10 * std::log10(255.0 * 255.0 / mse), 1e-9);
  EXPECT_LT(d->ssim, 1.0);
  EXPECT_EQ(d->diff.width, 64);
  Image small = a;
  small.width = 32;
  small.rgb.resize(32 * 48 * 3);
  EXPECT_FALSE(compare_images(a, small)) << "images of different sizes are refused";
}

TEST(Render, PngRoundTripsAndVideoFallsBackWhenItMust) {
  const fs::path dir = fs::temp_directory_path() / "lapsph_test_render";
  fs::remove_all(dir);
  fs::create_directories(dir);
  Image a;
  a.width = 32, a.height = 16;
  a.rgb.resize(32 * 16 * 3);
  for (std::size_t i = 0; i < a.rgb.size(); ++i) a.rgb[i] = static_cast<std::uint8_t>(i % 256);
  ASSERT_TRUE(write_png((dir / "a.png").string(), a));
  auto back = read_png((dir / "a.png").string());
  ASSERT_TRUE(back);
  EXPECT_EQ(back->rgb, a.rgb) << "PNG is lossless";
  EXPECT_FALSE(write_png((dir / "no" / "such" / "a.png").string(), a)) << "an unwritable path is an error";
  auto v = VideoOutput::open((dir / "clip.mp4").string(), 25, 32, 16);
  ASSERT_TRUE(v) << v.error().what();
  std::printf("  video: %s in %s %s\n", (*v)->codec().c_str(), fs::path((*v)->path()).filename().c_str(), (*v)->note().c_str());
  EXPECT_TRUE((*v)->codec() == "H.264" || (*v)->codec() == "MJPG");
  if ((*v)->codec() == "MJPG") {
    EXPECT_NE((*v)->note().find("H.264 is not available"), std::string::npos) << "the fallback is said";
  }
  for (int f = 0; f < 5; ++f) ASSERT_TRUE((*v)->add(a));
  const std::string written = (*v)->path();
  v->reset();
  EXPECT_GT(fs::file_size(written), 0u);
  fs::remove_all(dir);
}

// Bad input: a resolution of zero or over 8192 is refused by the scene; a missing shader file stops
// the renderer with the file named.
TEST(Render, BadResolutionAndMissingShadersAreRefused) {
  for (const char* bad : {"0", "8193"}) {
    auto s = parse_scene(std::string(R"({"format": "lapsph-scene", "version": 1, "materials": {"m": {"youngs_modulus": 1e4, "poisson_ratio": 0.3, "density": 1000}},
      "bodies": [{"name": "b", "material": "m", "spacing": 0.01, "shape": {"type": "sphere", "center": [0, 0, 0], "radius": 0.03}}],
      "render": {"width": )") + bad + R"(, "camera": {"type": "free", "eye": [0, -0.3, 0], "target": [0, 0, 0]}}})", "s.json");
    ASSERT_FALSE(s) << bad;
    EXPECT_EQ(s.error().path, "render.width");
    EXPECT_NE(s.error().message.find("from 1 to 8192"), std::string::npos) << s.error().what();
  }
  auto m = build(kSceneDir + "/fig3_block.json", 64, 48);
  ASSERT_TRUE(m) << m.error().what();
  const fs::path empty = fs::temp_directory_path() / "lapsph_no_shaders";
  fs::create_directories(empty);
  auto r = Renderer::create(*m, m->config.render, empty.string());
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().what().find("organ.vert"), std::string::npos) << r.error().what();
  EXPECT_NE(r.error().what().find("missing shader file"), std::string::npos) << r.error().what();
}

// The frames' surfaces follow a rigid rotation of the organs exactly with order-1 skinning (each
// vertex's offset from a particle turned by the particle's F, which the corrected gradient gives as
// the rotation itself), on the CPU and the GPU; the paper's eq. 12 (skinning_order 0) leaves the
// vertices behind by millimetres at 20 degrees, as the issue measured.
TEST(Render, OrderOneSkinningFollowsARigidRotation) {
  setenv("LP_NATIVE_VECTOR_WIDTH", "256", 1);
  auto m = build(kSceneDir + "/default.json", 160, 120, nullptr, 0);  // every prepared vertex
  ASSERT_TRUE(m) << m.error().what();
  const Mat3 R = Eigen::AngleAxisd(20.0 * M_PI / 180.0, Vec3(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  const Vec3 centre(0.05, 0.15, 0.38), t(0.004, -0.002, 0.003);
  State state;
  state.position = m->model.rest_position;
  for (Vec3& x : state.position) x = centre + R * (x - centre) + t;
  state.velocity.assign(state.position.size(), Vec3::Zero());
  for (int order : {1, 0}) {
    for (RenderDesc::Skinning where : {RenderDesc::kCpuSkinning, RenderDesc::kGpuSkinning}) {
      RenderDesc d = m->config.render;
      d.skinning_order = order, d.skinning = where;
      auto r = Renderer::create(*m, d, default_shader_dir());
      ASSERT_TRUE(r) << r.error().what();
      Image img;
      ASSERT_TRUE((*r)->render(*m, state, img));
      std::size_t organ = 0;
      for (std::size_t k = 0; k < m->model.bodies.size(); ++k) {
        const BodyInfo& info = m->config.bodies[k];
        if (info.surface.triangles.empty()) continue;
        std::vector<Vec3> x, n;
        ASSERT_TRUE((*r)->read_surface(organ++, x, n));
        ASSERT_EQ(x.size(), info.surface.vertices.size());
        double worst = 0.0;
        for (std::size_t v = 0; v < x.size(); ++v) worst = std::max(worst, (x[v] - (centre + R * (info.surface.vertices[v] - centre) + t)).norm());
        const char* name = where == RenderDesc::kCpuSkinning ? "CPU" : "GPU";
        if (order == 1) {
          // the vertex buffer holds floats: positions near 0.4 m round to 3e-8 m (the CPU skins in
          // double and uploads; the GPU also sums about 15 float terms)
          EXPECT_LT(worst, where == RenderDesc::kCpuSkinning ? 1e-7 : 2e-6) << name << ", body " << k;
        } else {
          EXPECT_GT(worst, 1e-3) << name << ", body " << k << ": eq. 12 lags under rotation";
        }
      }
    }
  }
}

// A missing compute shader is named when the scene asks for GPU skinning.
TEST(Render, GpuSkinningNamesAMissingComputeShader) {
  auto m = build(kSceneDir + "/fig3_block.json", 64, 48);
  ASSERT_TRUE(m) << m.error().what();
  const fs::path dir = fs::temp_directory_path() / "lapsph_no_skin_shader";
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const auto& f : fs::directory_iterator(default_shader_dir()))
    if (f.path().filename() != "skin.comp") fs::copy_file(f.path(), dir / f.path().filename());
  RenderDesc desc = m->config.render;
  desc.skinning = RenderDesc::kGpuSkinning;
  auto r = Renderer::create(*m, desc, dir.string());
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().what().find("skin.comp"), std::string::npos) << r.error().what();
  EXPECT_NE(r.error().what().find("missing shader file"), std::string::npos) << r.error().what();
  desc.skinning = RenderDesc::kCpuSkinning;
  EXPECT_TRUE(Renderer::create(*m, desc, dir.string())) << "the CPU path does not need it";
  fs::remove_all(dir);
}

// The contact-points debug view draws the organ particles an instrument touched in the last
// substep, in cyan, where they project, through the probe that hides them; a frame given no
// contacts has no cyan at all. The grid view draws the contact grid's occupied cells.
TEST(Render, ContactPointsViewDrawsTheTickContacts) {
  setenv("LP_NATIVE_VECTOR_WIDTH", "256", 1);
  auto scene = load_scene(kSceneDir + "/mask_drag.json");
  ASSERT_TRUE(scene) << scene.error().what();
  scene->render.width = 320, scene->render.height = 180;
  scene->render.contacts = true;
  scene->render.particles = RenderDesc::kNone;
  scene->instruments[0].keyframes[0].insertion = 0.0935;  // pressed 1.5 mm in from the start
  auto m = build_scene(*scene);
  ASSERT_TRUE(m) << m.error().what();
  State state = initial_state(m->model);
  Scratch scratch = make_scratch(m->model);
  ThreadPool pool(1);
  const std::shared_ptr<RigidWorld> rigid = RigidWorld::create(m->model);
  for (int t = 0; t < 5; ++t) step_tick(m->model, scripted_controls(m->model, state_time(m->model, state)), state, scratch, pool, rigid.get());
  ASSERT_FALSE(scratch.failure.failed) << scratch.failure.message;
  const TickFindings found = tick_findings(scratch);
  ASSERT_GE(found.contact_points.size(), 3u) << "the pressed ball touches the pad";
  auto r = Renderer::create(*m, m->config.render, default_shader_dir());
  ASSERT_TRUE(r) << r.error().what();
  Image with, without;
  ASSERT_TRUE((*r)->render(*m, state, with, found));
  ASSERT_TRUE((*r)->render(*m, state, without));
  auto cyan = [](const Image& im, int x, int y) {
    const std::uint8_t* p = &im.rgb[3 * (static_cast<std::size_t>(y) * im.width + x)];
    return p[1] > 150 && p[2] > 150 && p[0] < 100;
  };
  long cyan_with = 0, cyan_without = 0;
  for (int y = 0; y < with.height; ++y)
    for (int x = 0; x < with.width; ++x) cyan_with += cyan(with, x, y), cyan_without += cyan(without, x, y);
  EXPECT_EQ(cyan_without, 0);
  EXPECT_GT(cyan_with, 10);
  // each contact point lands where the camera projects it
  const CameraPose pose = camera_pose(m->config.render.camera, state_time(m->model, state));
  const Mat4 vp = projection_matrix(pose.fov_rad, 320.0 / 180.0) * view_matrix(pose);
  int on_target = 0;
  for (const Vec3& p : found.contact_points) {
    const Eigen::Vector4d c = vp * Eigen::Vector4d(p.x(), p.y(), p.z(), 1.0);
    const int x = static_cast<int>(std::floor((0.5 * c.x() / c.w() + 0.5) * 320)), y = static_cast<int>(std::floor((0.5 - 0.5 * c.y() / c.w()) * 180));
    if (x < 0 || y < 0 || x >= 320 || y >= 180) continue;
    on_target += cyan(with, x, y);
  }
  EXPECT_GT(on_target, static_cast<int>(found.contact_points.size()) / 2) << "of " << found.contact_points.size();
  // the grid view draws the contact grid the substep searched (paper Fig. 4): green cell edges,
  // on the grid's own lattice rather than the fallback of support-sized cells
  ASSERT_NE(found.contact_grid, nullptr);
  RenderDesc grid_desc = m->config.render;
  grid_desc.grid = true;
  grid_desc.contacts = false;
  auto g = Renderer::create(*m, grid_desc, default_shader_dir());
  ASSERT_TRUE(g) << g.error().what();
  Image contact_grid, fallback_grid;
  ASSERT_TRUE((*g)->render(*m, state, contact_grid, found));
  ASSERT_TRUE((*g)->render(*m, state, fallback_grid));
  long green = 0;
  for (std::size_t p = 0; p < contact_grid.rgb.size(); p += 3)
    green += contact_grid.rgb[p + 1] > 150 && contact_grid.rgb[p] < 120 && contact_grid.rgb[p + 2] < 120;
  EXPECT_GT(green, 200) << "cell edges drawn";
  EXPECT_NE(contact_grid.rgb, fallback_grid.rgb) << "the contact grid's cells, not the fallback's";
}

// The strain and stress sprites read the deformation: at rest every sprite is blue (zero on the
// map); stretched 15 % along x (Green strain 0.16, a stress of about 15 % of E, both past the map's
// 10 % top) they turn red.
TEST(Render, StrainAndStressSpritesShowTheDeformation) {
  setenv("LP_NATIVE_VECTOR_WIDTH", "256", 1);
  for (auto view : {RenderDesc::kStrain, RenderDesc::kStress}) {
    SceneDesc scene;
    auto m = build(kSceneDir + "/fig3_block.json", 160, 120, &scene);
    ASSERT_TRUE(m) << m.error().what();
    m->config.render.particles = view;
    m->config.render.organs = false;
    auto r = Renderer::create(*m, m->config.render, default_shader_dir());
    ASSERT_TRUE(r) << r.error().what();
    State rest = initial_state(m->model), stretched = rest;
    Vec3 centre = Vec3::Zero();
    for (const Vec3& p : rest.position) centre += p / static_cast<double>(rest.position.size());
    for (Vec3& p : stretched.position) p.x() = centre.x() + 1.15 * (p.x() - centre.x());
    auto count = [](const Image& im, long& red, long& blue) {
      red = blue = 0;
      for (std::size_t p = 0; p < im.rgb.size(); p += 3) {
        red += im.rgb[p] > im.rgb[p + 2] + 40;
        blue += im.rgb[p + 2] > im.rgb[p] + 40;
      }
    };
    Image a, b;
    ASSERT_TRUE((*r)->render(*m, rest, a));
    ASSERT_TRUE((*r)->render(*m, stretched, b));
    long red_a, blue_a, red_b, blue_b;
    count(a, red_a, blue_a);
    count(b, red_b, blue_b);
    const char* name = view == RenderDesc::kStrain ? "strain" : "stress";
    EXPECT_EQ(red_a, 0) << name << ": nothing is red at rest";
    EXPECT_GT(blue_a, 200) << name;
    EXPECT_GT(red_b, 200) << name;
    EXPECT_LT(blue_b, red_b / 10) << name << ": stretched, the sprites are red";
  }
}

// The frame's level of detail (render.triangles, "auto" by default: one organ triangle per 12
// pixels). At 320x240 the default scene's 25,000 prepared triangles are 3 pixels each; the organs
// are drawn decimated to 6,400 together, each a closed, outward surface of its share, skinned from
// the same particles (weights summing to 1), while the VTK surfaces keep the prepared mesh. The
// frame hardly changes: with the organs bent (so that the skin, not only the rest surface, is
// compared) the decimated frame scores SSIM 0.990 against the full one (0.989 for the default
// scene at 0.1 s against its golden); the bound is 1.5x that deficit, 0.985, and a frame of the
// full mesh bent 1.4x as far scores below it.
TEST(Render, SmallFramesDrawTheOrgansAtTheirLevelOfDetail) {
  setenv("LP_NATIVE_VECTOR_WIDTH", "256", 1);
  SceneDesc desc;
  auto small = build(kSceneDir + "/default.json", 320, 240, &desc);
  ASSERT_TRUE(small) << small.error().what();
  std::size_t drawn = 0, prepared = 0;
  for (const BodyInfo& b : small->config.bodies) {
    ASSERT_FALSE(b.decimated_surface.triangles.empty()) << "both organs are decimated at 320x240";
    drawn += b.drawn_surface().triangles.size(), prepared += b.surface.triangles.size();
    EXPECT_EQ(b.drawn_surface().open_or_inconsistent_edges(), 0) << "a closed, consistently oriented surface";
    EXPECT_GT(b.drawn_surface().enclosed_volume(), 0.97 * b.surface.enclosed_volume()) << "the organ keeps its volume";
    EXPECT_LT(b.drawn_surface().enclosed_volume(), 1.03 * b.surface.enclosed_volume());
    const SkinWeights& w = b.drawn_skin();
    ASSERT_EQ(w.begin.size(), b.drawn_surface().vertices.size() + 1);
    for (std::size_t v = 0; v + 1 < w.begin.size(); ++v) {
      double sum = 0.0;
      for (std::int32_t k = w.begin[v]; k < w.begin[v + 1]; ++k) sum += w.weight[static_cast<std::size_t>(k)];
      ASSERT_NEAR(sum, 1.0, 1e-12) << "vertex " << v;
    }
  }
  EXPECT_EQ(prepared, 25000u) << "the VTK surfaces keep the prepared mesh";
  EXPECT_LE(drawn, 320u * 240u / 12u);
  EXPECT_GE(drawn, 320u * 240u / 12u - 10u) << "each organ its share of the budget";
  auto large = build(kSceneDir + "/default.json", 640, 480);
  ASSERT_TRUE(large);
  for (const BodyInfo& b : large->config.bodies) EXPECT_TRUE(b.decimated_surface.triangles.empty()) << "25,000 fit 640x480";
  desc.render.triangles = 0;  // "all": as prepared, whatever the frame
  auto all = build_scene(desc);
  ASSERT_TRUE(all);
  for (const BodyInfo& b : all->config.bodies) EXPECT_TRUE(b.decimated_surface.triangles.empty());

  auto r_small = Renderer::create(*small, small->config.render, default_shader_dir());
  auto r_all = Renderer::create(*all, all->config.render, default_shader_dir());
  ASSERT_TRUE(r_small && r_all);
  // the organs bent: x moves with the square of the height from their centre, up to about 1 cm (and
  // 1.4 times that for the comparison frame). Not an affine field, which order-1 skinning would
  // carry exactly whichever particles a vertex were bound to
  Vec3 centre = Vec3::Zero();
  for (const Vec3& p : small->model.rest_position) centre += p;
  centre /= static_cast<double>(small->model.rest_position.size());
  auto sheared = [&](double k) {
    State s;
    s.position = small->model.rest_position;
    s.velocity.assign(s.position.size(), Vec3::Zero());
    for (Vec3& p : s.position) p.x() += k * (p.z() - centre.z()) * (p.z() - centre.z());
    return s;
  };
  Image coarse, full, full_more;
  ASSERT_TRUE((*r_small)->render(*small, sheared(4.0), coarse));
  ASSERT_TRUE((*r_all)->render(*all, sheared(4.0), full));
  ASSERT_TRUE((*r_all)->render(*all, sheared(5.6), full_more));
  auto same = compare_images(full, coarse);
  auto more = compare_images(full, full_more);
  ASSERT_TRUE(same && more);
  std::printf("  decimated to %zu triangles: SSIM %.4f, PSNR %.1f dB against all 25,000; bent 1.4x: SSIM %.4f\n", drawn, same->ssim,
              same->psnr_db, more->ssim);
  EXPECT_GT(same->ssim, 0.985);
  EXPECT_GT(more->ssim, 0.0);
  EXPECT_LT(more->ssim, 0.985) << "the bound tells a frame bent 1.4x apart";
}
