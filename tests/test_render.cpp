// Headless rendering: the EGL context starts without a display (llvmpipe on a machine without a
// GPU), frames are deterministic, the laparoscope keeps its shaft through the trocar, image
// comparison measures what it says, and bad render settings are refused.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "lapsph/image.h"
#include "lapsph/render.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

const std::string kSceneDir = std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes";

Expected<Model> build(const std::string& scene_file, int width, int height, SceneDesc* out = nullptr) {
  auto scene = load_scene(scene_file);
  if (!scene) return scene.error();
  scene->render.width = width, scene->render.height = height;
  if (out) *out = *scene;
  return build_model(*scene);
}


}  // namespace

TEST(Render, HeadlessContextDrawsTheDefaultSceneDeterministically) {
  setenv("LP_NATIVE_VECTOR_WIDTH", "256", 1);  // llvmpipe's SIMD width, pinned as for the goldens
  auto m = build(kSceneDir + "/default.json", 160, 120);
  ASSERT_TRUE(m) << m.error().what();
  auto r = Renderer::create(*m, m->render, default_shader_dir());
  ASSERT_TRUE(r) << r.error().what();
  std::printf("  renderer: %s, %s\n", (*r)->gl_renderer().c_str(), (*r)->gl_version().c_str());
  EXPECT_NE((*r)->gl_version().find("4."), std::string::npos) << "an OpenGL 4.x core context";
  State state;
  state.position = m->rest_position;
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
  auto r2 = Renderer::create(*m, m->render, default_shader_dir());
  ASSERT_TRUE(r2);
  Image d;
  ASSERT_TRUE((*r2)->render(*m, state, d));
  EXPECT_EQ(d.rgb, a.rgb);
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
  auto r = Renderer::create(*m, m->render, empty.string());
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().what().find("organ.vert"), std::string::npos) << r.error().what();
  EXPECT_NE(r.error().what().find("missing shader file"), std::string::npos) << r.error().what();
}
