// The lapsph executable end to end: exit codes, one-line errors, the default scene, the README's
// examples, and that a failed run never leaves a folder that looks finished.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "cli_run.h"
#include "lapsph/organ/isolate.h"
#include "test_scenes.h"

namespace fs = std::filesystem;

namespace {

const std::string kDefault = std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/default.json";

std::string slurp_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

}  // namespace

TEST(Cli, VersionAndHelp) {
  Result v = run_lapsph("--version");
  EXPECT_EQ(v.code, 0);
  EXPECT_NE(v.output.find("lapsph 0."), std::string::npos);
  Result h = run_lapsph("--help");
  EXPECT_EQ(h.code, 0);
  for (const char* s : {"run SCENE", "--out DIR", "--duration S", "--threads N", "--realtime", "validate SCENE"})
    EXPECT_NE(h.output.find(s), std::string::npos) << s;
}

TEST(Cli, UsageErrorsExitTwo) {
  EXPECT_EQ(run_lapsph("").code, 2);
  EXPECT_EQ(run_lapsph("simulate x.json").code, 2);
  Result t = run_lapsph("run " + kDefault + " --threads zero");
  EXPECT_EQ(t.code, 2);
  EXPECT_NE(t.output.find("--threads: expected an integer from 1 to 256, found 'zero'"), std::string::npos) << t.output;
  EXPECT_EQ(run_lapsph("run " + kDefault + " --duration -1").code, 2);
  EXPECT_EQ(run_lapsph("validate " + kDefault + " --realtime").code, 2) << "validate takes no run options";
  Result c = run_lapsph("run " + kDefault + " --catch-up");
  EXPECT_EQ(c.code, 2);
  EXPECT_NE(c.output.find("--catch-up: it sets how --realtime paces; give --realtime too"), std::string::npos) << c.output;
}

TEST(Cli, MissingSceneFile) {
  Result r = run_lapsph("validate no/such.json");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.output, "lapsph: error: no/such.json: no such file\n");
}

TEST(Cli, BadSceneNamesFileFieldAndReasonOnOneLine) {
  fs::path dir = fresh_dir("bad");
  std::string text = slurp(std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/fig3_block.json");
  text.replace(text.find("\"spacing\": 0.004"), 16, "\"spacing\": -1");
  std::ofstream(dir / "bad.json") << text;
  Result r = run_lapsph("run " + (dir / "bad.json").string() + " --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.output, "lapsph: error: " + (dir / "bad.json").string() +
                          ": bodies[0].spacing: expected a positive particle spacing in m, found -1\n");
  EXPECT_FALSE(fs::exists(dir / "out")) << "nothing is written for a scene that is refused";
  fs::remove_all(dir);
}

// Regression guard: the lines `validate` prints, pinned as they are (what a user reads).
TEST(Cli, ValidateDescribesWhatItWouldBuild) {
  Result r = run_lapsph("validate " + std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/fig3_block.json");
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* s : {"particles: 3000", "liver_block", "[off]   contact: one body and no instrument",
                        "[built] renderer: 640x480, free camera, PNG frames", "[built] constraints", "[built] elasticity: total-Lagrangian SPH",
                        "substeps: 15 per tick at rest", "[off]   surface_output: no body has a display surface"})
    EXPECT_NE(r.output.find(s), std::string::npos) << s << "\n" << r.output;
}

// The shipped default scene is the CT liver and right kidney, with display surfaces, in contact with
// each other and with a grasper. Regression guard: the voxel counts and volumes are pinned from a
// run, as printed by `validate` (the label map's own counts are checked in test_prepare.cpp).
TEST(Cli, DefaultSceneIsTheCtLiverAndKidney) {
  Result r = run_lapsph("validate " + kDefault);
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* s : {"bodies: 2", "liver: volume file=example_seg_fast_force_split.nii.gz label=5", "(41692 voxels, 1126 mL)",
                        "kidney_right: volume file=example_seg_fast_force_split.nii.gz label=2", "(7134 voxels, 192.6 mL)",
                        "[built] surface_output: skinned organ surfaces", "[built] contact: uniform grid",
                        "1 instrument(s), organ-organ pairs", "[built] haptics"})
    EXPECT_NE(r.output.find(s), std::string::npos) << s << "\n" << r.output;
}

// lapsph prepare: a label map and a mesh become model files; bad sources exit 2 naming the problem.
TEST(Cli, PrepareWritesAModelFileAndRefusesBadSources) {
  fs::path dir = fresh_dir("prepare");
  const std::string labels = std::string(LAPSPH_SOURCE_DIR) + "/assets/data/totalseg/example_seg_fast_force_split.nii.gz";
  Result ok = run_lapsph("prepare " + labels + " --label 2 --particles 1000 --triangles 2000 --out " + (dir / "k.lapm").string());
  ASSERT_EQ(ok.code, 0) << ok.output;
  EXPECT_NE(ok.output.find("organ: 7134 voxels, 192.6 mL"), std::string::npos) << "the selected organ's volume is printed\n" << ok.output;
  EXPECT_NE(ok.output.find("0 open or flipped edges"), std::string::npos) << ok.output;
  EXPECT_EQ(ok.output.find("\r"), std::string::npos) << "no progress bar when the output is not a terminal";
  EXPECT_EQ(slurp(dir / "k.lapm").rfind("LAPSPH-ORGAN\n", 0), 0u) << "a model file";
  Result absent = run_lapsph("prepare " + labels + " --label 250 --particles 1000 --out " + (dir / "x.lapm").string());
  EXPECT_EQ(absent.code, 2);
  EXPECT_NE(absent.output.find("labels present: 0, 1, 2, 3"), std::string::npos) << absent.output;
  std::ofstream(dir / "open.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\n";
  Result open = run_lapsph("prepare " + (dir / "open.obj").string() + " --spacing 0.0002 --out " + (dir / "o.lapm").string());
  EXPECT_EQ(open.code, 2);
  EXPECT_NE(open.output.find("not closed: 3 boundary edges"), std::string::npos) << open.output;
  // a truncated .nii.gz
  {
    std::ifstream in(labels, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir / "cut.nii.gz", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  Result cut = run_lapsph("prepare " + (dir / "cut.nii.gz").string() + " --label 5 --particles 100 --out " + (dir / "c.lapm").string());
  EXPECT_EQ(cut.code, 2);
  EXPECT_NE(cut.output.find("cut.nii.gz"), std::string::npos) << cut.output;
  EXPECT_NE(cut.output.find("truncated"), std::string::npos) << cut.output;
  Result usage = run_lapsph("prepare " + labels + " --particles 100 --out " + (dir / "u.lapm").string());
  EXPECT_EQ(usage.code, 2);
  EXPECT_NE(usage.output.find("exactly one of --label N or --window LO HI"), std::string::npos) << usage.output;
  fs::remove_all(dir);
}

// --lattice-anchor (Mesh.ALatticeAnchorPutsCellFacesOnItsPlanes, through the command line): a
// 20 x 30 x 40 mm box with a corner at the anchor is tiled by 4 x 6 x 8 whole cells at 5 mm, where
// the lattice centred on the mask straddles every face (247 particles, those on the faces part
// cells). A point that is not three finite numbers is refused naming the flag.
TEST(Cli, PrepareLatticeAnchorTilesAMeshBoxWithWholeCells) {
  fs::path dir = fresh_dir("anchor");
  std::ofstream(dir / "box.obj") << lapsph::test::box_obj_text({0, 0, 0}, {20, 30, 40});
  const std::string box = (dir / "box.obj").string();
  Result anchored = run_lapsph("prepare " + box + " --spacing 0.005 --lattice-anchor 0 0 0 --out " + (dir / "a.lapm").string());
  ASSERT_EQ(anchored.code, 0) << anchored.output;
  EXPECT_NE(anchored.output.find("particles: 192 at 5.00 mm"), std::string::npos) << anchored.output;
  Result centred = run_lapsph("prepare " + box + " --spacing 0.005 --out " + (dir / "c.lapm").string());
  ASSERT_EQ(centred.code, 0) << centred.output;
  EXPECT_NE(centred.output.find("particles: 247 at 5.00 mm"), std::string::npos) << centred.output;
  Result bad = run_lapsph("prepare " + box + " --spacing 0.005 --lattice-anchor 0 0 nan --out " + (dir / "b.lapm").string());
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("--lattice-anchor: expected a number, found 'nan'"), std::string::npos) << bad.output;
  fs::remove_all(dir);
}

TEST(Cli, RunDefaultSceneWritesEveryOutputAndTheSummaryLast) {
  fs::path dir = fresh_dir("default");
  Result r = run_lapsph("run " + kDefault + " --duration 0.04 --threads 2 --out " + (dir / "o").string());
  ASSERT_EQ(r.code, 0) << r.output;
  auto j = nlohmann::json::parse(slurp(dir / "o" / "summary.json"));
  EXPECT_EQ(j["status"], "completed");
  EXPECT_EQ(j["ticks"], 40);
  EXPECT_EQ(j["frames"], 3) << "ticks 0, 20, 40";
  for (const auto& f : j["outputs"]) EXPECT_TRUE(fs::exists(dir / "o" / f.get<std::string>())) << f;
  std::istringstream csv(slurp(dir / "o" / "probes.csv"));
  int lines = 0;
  for (std::string l; std::getline(csv, l);) ++lines;
  EXPECT_EQ(lines, 1 + 41) << "header, then ticks 0..40";
  fs::remove_all(dir);
}

TEST(Cli, RealtimeRunReportsItsPacing) {
  fs::path dir = fresh_dir("rt");
  Result r = run_lapsph("run " + kDefault + " --duration 0.02 --realtime --out " + (dir / "o").string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("real time: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("deadlines missed"), std::string::npos) << r.output;
  auto j = nlohmann::json::parse(slurp(dir / "o" / "summary.json"));
  EXPECT_EQ(j["pacing"]["mode"], "realtime");
  fs::remove_all(dir);
}

TEST(Cli, FailedRunExitsOneWithAFailedSummaryAndNoNonFiniteNumbers) {
  fs::path dir = fresh_dir("overflow");
  // m g = 1e12 kg/m^3 * 1e-6 m^3 * 1e308 m/s^2 overflows a double on the first tick
  std::ofstream(dir / "overflow.json") << R"({"format": "lapsph-scene", "version": 1, "simulation": {"gravity": [0, 0, -1e308]},
    "materials": {"m": {"youngs_modulus": 1e4, "poisson_ratio": 0.3, "density": 1e12}},
    "bodies": [{"name": "b", "material": "m", "spacing": 0.01, "shape": {"type": "sphere", "center": [0, 0, 0], "radius": 0.03}}]})";
  Result r = run_lapsph("run " + (dir / "overflow.json").string() + " --out " + (dir / "o").string());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("non-finite"), std::string::npos) << r.output;
  auto j = nlohmann::json::parse(slurp(dir / "o" / "summary.json"));
  EXPECT_EQ(j["status"], "failed");
  const std::regex non_finite("(^|[^a-z])(nan|inf)([^a-z]|$)", std::regex::icase);
  for (const auto& e : fs::directory_iterator(dir / "o"))
    EXPECT_FALSE(std::regex_search(slurp(e.path()), non_finite)) << e.path();
  fs::remove_all(dir);
}

TEST(Cli, UnwritableOutputFolder) {
  fs::path dir = fresh_dir("unwritable");
  std::ofstream(dir / "file") << "x";
  Result r = run_lapsph("run " + kDefault + " --out " + (dir / "file" / "o").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--out: cannot create the output folder"), std::string::npos) << r.output;
  fs::remove_all(dir);
}

// Every shipped scene validates and runs.
TEST(Cli, EveryShippedSceneValidatesAndRuns) {
  fs::path dir = fresh_dir("shipped");
  int count = 0;
  for (const auto& e : fs::directory_iterator(std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes")) {
    if (e.path().extension() != ".json") continue;
    ++count;
    Result v = run_lapsph("validate " + e.path().string());
    EXPECT_EQ(v.code, 0) << e.path() << "\n" << v.output;
    Result r = run_lapsph("run " + e.path().string() + " --duration 0.01 --out " + (dir / "o").string());
    EXPECT_EQ(r.code, 0) << e.path() << "\n" << r.output;
  }
  EXPECT_GE(count, 2);
  fs::remove_all(dir);
}

// Every ```jsonc block in README.md is a scene: it must validate and run. Their paths are written as
// from assets/scenes/, so the examples sit in a copy of that layout whose data links to the tree's.
TEST(Cli, EveryReadmeExampleValidatesAndRuns) {
  const std::string readme = slurp(std::string(LAPSPH_SOURCE_DIR) + "/README.md");
  const fs::path root = fresh_dir("readme");
  fs::create_directories(root / "assets" / "scenes");
  fs::create_directory_symlink(std::string(LAPSPH_SOURCE_DIR) + "/assets/data", root / "assets" / "data");
  fs::create_directory_symlink(std::string(LAPSPH_SOURCE_DIR) + "/tests", root / "tests");
  const fs::path dir = root / "assets" / "scenes";
  int count = 0;
  const std::string fence = "```jsonc\n";
  for (std::size_t at = readme.find(fence); at != std::string::npos; at = readme.find(fence, at), ++count) {
    at += fence.size();
    const std::size_t end = readme.find("```", at);
    ASSERT_NE(end, std::string::npos) << "unterminated example";
    const fs::path scene = dir / ("example" + std::to_string(count) + ".json");
    std::ofstream(scene) << readme.substr(at, end - at);
    Result v = run_lapsph("validate " + scene.string());
    EXPECT_EQ(v.code, 0) << "README example " << count << ":\n" << v.output;
    Result r = run_lapsph("run " + scene.string() + " --duration 0.01 --out " + (dir / "o").string());
    EXPECT_EQ(r.code, 0) << "README example " << count << ":\n" << r.output;
    at = end + 3;
  }
  EXPECT_GE(count, 2) << "README.md documents the scene format and organ bodies with examples";
  fs::remove_all(root);
}

// Regression guard (a snapshot of this renderer's output, not an independent reference).
// Image regression: each golden in tests/golden/ is re-rendered headless (the last frame of 0.1 s at
// 320x240, as tools/refresh-goldens.sh made it) and compared: exact when the renderer is the one
// and the CPU target that made the goldens (RENDERER.txt), and within tolerance always. The tolerance (PSNR >= 38 dB,
// SSIM >= 0.985, under 0.5 % of pixels off by more than 8 levels) is for another rasteriser's edge
// pixels and another build's roundings (the default scene's liver edge: 0.06 % of pixels, 61.7 dB, between an
// AVX-512 and an AVX2 build); it is not loose enough for a moved camera: a trocar 1 mm to the side measured 0.75 % of
// pixels, 34.7 dB and SSIM 0.978 on the kidney, and must fail it.
TEST(Cli, GoldenImagesRenderHeadlessAndMatch) {
  const std::string golden = std::string(LAPSPH_SOURCE_DIR) + "/tests/golden";
  // RENDERER.txt: the renderer that made the goldens, then "cpu: " and the CPU target of the build
  // (summary.json's cpu_target): a build for another target steps the organs with other roundings
  std::istringstream made(slurp(golden + "/RENDERER.txt"));
  std::string renderer, cpu;
  std::getline(made, renderer);
  std::getline(made, cpu);
  if (cpu.rfind("cpu: ", 0) == 0) cpu.erase(0, 5);
  fs::path dir = fresh_dir("golden");
  setenv("LP_NATIVE_VECTOR_WIDTH", "256", 1);
  for (const std::string scene : {"default", "fig3_block", "kidney_mesh", "mask_drag"}) {
    const fs::path out = dir / scene;
    // mask_drag at 0.3 s, once its probe is pressed in and shows its contact points
    const bool pressed = scene == "mask_drag";
    Result r = run_lapsph("run " + std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/" + scene + ".json --duration " + (pressed ? "0.3" : "0.1") +
                      " --resolution 320x240 --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.output;
    const fs::path last = out / (pressed ? "frame_000015.png" : "frame_000005.png");
    ASSERT_TRUE(fs::exists(last)) << scene << ": " << r.output;
    auto j = nlohmann::json::parse(slurp(out / "summary.json"));
    const std::string made_by = j["render"]["gl_renderer"].get<std::string>() + " | " + j["render"]["gl_version"].get<std::string>();
    const std::string built_for = j["cpu_target"].get<std::string>();
    Result exact = run_lapsph("compare " + golden + "/" + scene + ".png " + last.string() + " --diff " + (out / "diff.png").string());
    std::printf("  %s (%s, %s):\n%s", scene.c_str(), made_by.c_str(), built_for.c_str(), exact.output.c_str());
    if (made_by == renderer && built_for == cpu) {
      EXPECT_NE(exact.output.find("max_abs_diff 0\n"), std::string::npos) << scene << ": the same renderer must give the same pixels";
    }
    Result near = run_lapsph("compare " + golden + "/" + scene + ".png " + last.string() +
                         " --threshold 8 --max-fraction 0.005 --min-psnr 38 --min-ssim 0.985");
    EXPECT_EQ(near.code, 0) << scene << ":\n" << near.output;
  }
  // the tolerance can fail: the kidney seen from a trocar 1 mm to the side
  fs::create_directories(dir / "assets" / "scenes");
  fs::create_directory_symlink(std::string(LAPSPH_SOURCE_DIR) + "/assets/data", dir / "assets" / "data");
  std::string text = slurp(std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/kidney_mesh.json");
  const std::string trocar = "\"trocar\": [-0.20, 0.02, 0.089]";
  ASSERT_NE(text.find(trocar), std::string::npos);
  text.replace(text.find(trocar), trocar.size(), "\"trocar\": [-0.20, 0.021, 0.089]");
  std::ofstream(dir / "assets" / "scenes" / "moved.json") << text;
  Result r = run_lapsph("run " + (dir / "assets" / "scenes" / "moved.json").string() + " --duration 0.1 --resolution 320x240 --out " + (dir / "moved").string());
  ASSERT_EQ(r.code, 0) << r.output;
  Result moved = run_lapsph("compare " + golden + "/kidney_mesh.png " + (dir / "moved" / "frame_000005.png").string() +
                        " --threshold 8 --max-fraction 0.005 --min-psnr 38 --min-ssim 0.985");
  EXPECT_EQ(moved.code, 3) << "a 1 mm camera move must fail the tolerance:\n" << moved.output;
  fs::remove_all(dir);
}

// When EGL cannot start or a shader is missing, the simulation still runs, with rendering off and a
// warning that names the platform or the file.
TEST(Cli, RenderingFailsSoftlyWithTheReason) {
  fs::path dir = fresh_dir("norender");
  const std::string scene = std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/fig3_block.json";
  setenv("LAPSPH_EGL_PLATFORM", "bogus", 1);
  Result egl = run_lapsph("run " + scene + " --duration 0.01 --out " + (dir / "a").string());
  unsetenv("LAPSPH_EGL_PLATFORM");
  EXPECT_EQ(egl.code, 0) << egl.output;
  EXPECT_NE(egl.output.find("warning: rendering is off: LAPSPH_EGL_PLATFORM: expected surfaceless or device"), std::string::npos) << egl.output;
  EXPECT_FALSE(fs::exists(dir / "a" / "frame_000000.png"));
  EXPECT_TRUE(fs::exists(dir / "a" / "summary.json"));
  setenv("LAPSPH_SHADER_DIR", (dir / "no_shaders").c_str(), 1);
  Result shaders = run_lapsph("run " + scene + " --duration 0.01 --out " + (dir / "b").string());
  unsetenv("LAPSPH_SHADER_DIR");
  EXPECT_EQ(shaders.code, 0) << shaders.output;
  EXPECT_NE(shaders.output.find("organ.vert: missing shader file"), std::string::npos) << shaders.output;
  Result bad = run_lapsph("run " + scene + " --resolution 0x240 --out " + (dir / "c").string());
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("--resolution: expected WIDTHxHEIGHT"), std::string::npos) << bad.output;
  fs::remove_all(dir);
}

// Instructors replay a recorded session: instruments.csv drives the instruments instead of the
// keyframes and gives the same state, bit for bit; a recording cut off mid-row replays up to its
// last whole tick, and that state equals the original run's at the same tick.
TEST(Cli, ARecordedSessionReplaysBitForBitAndACutRecordingToItsLastWholeTick) {
  const fs::path dir = fresh_dir("replay");
  const std::string scene = (dir / "press.json").string();
  std::ofstream(scene) << lapsph::test::kPressScene;
  auto hash_of = [](const std::string& out) {
    const auto at = out.find("state hash ");
    return at == std::string::npos ? std::string("(none)") : out.substr(at + 11, 16);
  };
  Result rec = run_lapsph("run " + scene + " --out " + (dir / "rec").string());
  ASSERT_EQ(rec.code, 0) << rec.output;
  const fs::path csv = dir / "rec" / "instruments.csv";
  ASSERT_TRUE(fs::exists(csv));
  EXPECT_EQ(slurp(dir / "rec" / "summary.json").find("\"ticks_in_contact\": 0,"), std::string::npos) << "the probe touched the pad";
  Result again = run_lapsph("run " + scene + " --replay " + csv.string() + " --out " + (dir / "again").string());
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_EQ(hash_of(again.output), hash_of(rec.output));
  // the recording's rows are identical: the replay recorded what it replayed
  EXPECT_EQ(slurp(dir / "again" / "instruments.csv"), slurp(csv));
  // a recording starts from its own first row, not from the scene's keyframes: replayed against the
  // same scene scripted to start 3 mm further out, the run is still the recorded one, bit for bit
  std::string moved = slurp(scene);
  const std::string first = "{\"time\": 0, \"insertion\": 0.093}";
  ASSERT_NE(moved.find(first), std::string::npos);
  moved.replace(moved.find(first), first.size(), "{\"time\": 0, \"insertion\": 0.090}");
  std::ofstream(dir / "moved.json") << moved;
  Result elsewhere = run_lapsph("run " + (dir / "moved.json").string() + " --replay " + csv.string() + " --out " + (dir / "elsewhere").string());
  ASSERT_EQ(elsewhere.code, 0) << elsewhere.output;
  EXPECT_EQ(hash_of(elsewhere.output), hash_of(rec.output));
  EXPECT_EQ(slurp(dir / "elsewhere" / "instruments.csv"), slurp(csv));

  // cut the file in the middle of the row of tick 100
  std::string text = slurp(csv);
  const auto row = text.find("\n100,");
  ASSERT_NE(row, std::string::npos);
  fs::create_directories(dir / "cut");
  std::ofstream(dir / "cut" / "instruments.csv", std::ios::binary) << text.substr(0, row + 20);
  Result cut = run_lapsph("run " + scene + " --replay " + (dir / "cut" / "instruments.csv").string() + " --out " +
                      (dir / "cut_run").string());
  ASSERT_EQ(cut.code, 0) << cut.output;
  EXPECT_NE(cut.output.find("cut off; it replays up to tick 99"), std::string::npos) << cut.output;
  EXPECT_NE(cut.output.find("the recording ends at tick 99"), std::string::npos) << cut.output;
  Result short_run = run_lapsph("run " + scene + " --duration 0.099 --out " + (dir / "short").string());
  ASSERT_EQ(short_run.code, 0) << short_run.output;
  EXPECT_EQ(hash_of(cut.output), hash_of(short_run.output));
  EXPECT_NE(slurp(dir / "cut_run" / "summary.json").find("\"ended_early\""), std::string::npos);

  // a recording of other instruments, or no recording at all, is refused by name
  std::ofstream(dir / "bad.csv") << "tick,time\n0,0\n";
  Result bad = run_lapsph("run " + scene + " --replay " + (dir / "bad.csv").string() + " --out " + (dir / "bad").string());
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_NE(bad.output.find("bad.csv: line 1"), std::string::npos) << bad.output;
}

// An instructor's free camera: --camera renders the run from another eye, here the block seen from
// its side instead of the scene's camera; the same eye gives the same pixels, another eye others,
// and a malformed one is refused by name.
TEST(Cli, FreeCameraForReplayFromAnotherViewpoint) {
  fs::path dir = fresh_dir("free_camera");
  const std::string scene = std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/fig3_block.json";
  auto run = [&](const std::string& name, const std::string& camera) {
    return run_lapsph("run " + scene + " --duration 0.02 --resolution 96x72 --camera " + camera + " --out " + (dir / name).string());
  };
  Result side = run("side", "0.25,0,0.05,0,0,0.05"), again = run("again", "0.25,0,0.05,0,0,0.05"), front = run("front", "0,-0.25,0.05,0,0,0.05");
  ASSERT_EQ(side.code, 0) << side.output;
  ASSERT_EQ(again.code, 0) << again.output;
  ASSERT_EQ(front.code, 0) << front.output;
  auto frame = [&](const std::string& name) { return slurp(dir / name / "frame_000000.png"); };
  EXPECT_FALSE(frame("side").empty());
  EXPECT_EQ(frame("side"), frame("again"));
  // different pixels from the two eyes: the block is in view of both (two black frames would match)
  EXPECT_NE(frame("side"), frame("front"));
  auto summary = nlohmann::json::parse(slurp(dir / "side" / "summary.json"));
  EXPECT_EQ(summary["render"]["skinning"], "cpu") << "the summary says where the surfaces were skinned";
  for (const char* bad : {"0.25,0,0.05,0,0", "0.25,0,0.05,0,0,0.05,1", "a,b,c,d,e,f", "0,0,0,0,0,0"}) {
    Result r = run_lapsph("run " + scene + " --camera " + std::string(bad) + " --out " + (dir / "bad").string());
    EXPECT_EQ(r.code, 2) << bad;
    EXPECT_NE(r.output.find("--camera: expected EX,EY,EZ,TX,TY,TZ"), std::string::npos) << r.output;
  }
  fs::remove_all(dir);
}

// A run clears its previous run's files from its folder, so the folder must be one of its own: an
// empty --out and the root of the file system are refused by name (neither used to be).
TEST(Cli, AnEmptyOrRootOutputFolderIsRefused) {
  Result empty = run_lapsph("run " + kDefault + " --out ''");
  EXPECT_EQ(empty.code, 2) << empty.output;
  EXPECT_NE(empty.output.find("--out: expected a folder, found an empty name"), std::string::npos) << empty.output;
  Result root = run_lapsph("run " + kDefault + " --duration 0.001 --out /");
  EXPECT_EQ(root.code, 2) << root.output;
  EXPECT_NE(root.output.find("the root of the file system"), std::string::npos) << root.output;
}

// Every reader refuses a lying header with exit 2, naming the file and the field, whatever the
// claimed size, inside a small address space: the executable runs under `ulimit -v` set to what it
// needs to start and refuse a missing file (its libraries map most of that), plus 100 MB. A reader
// that sized a buffer from the header would die of it (std::bad_alloc is an internal error, exit
// 1). The claims: NIfTI 32767^3 voxels, NIfTI 1000^3 in a 362-byte file, NRRD and MetaImage sizes
// of 2^32 x 2^32, a NRRD whose data file is /dev/zero, a binary STL of 2^31 triangles in 84
// bytes, a DICOM slice of 65535 x 65535 pixels (decoded by GDCM in a child, which inherits
// the limit), one whose pixel data's fragment claims 3.75 GB, and a PLY and an OFF of 2e9 vertices. The seconds each refusal took are printed, not asserted (the machines are shared).
// Not under AddressSanitizer, whose shadow memory needs terabytes of address space.
TEST(Cli, LyingHeadersAreRefusedInASmallAddressSpace) {
  if (lapsph::kAddressSanitizer) GTEST_SKIP() << "AddressSanitizer reserves terabytes of address space";
  fs::path dir = fresh_dir("lying");
  auto under_limit = [&](long kb, const std::string& args) {
    return lapsph_command("ulimit -v " + std::to_string(kb) + "; " + std::string(LAPSPH_EXE) + " " + args);
  };
  const std::string out = " --out " + (dir / "x.lapm").string();
  // the smallest address space (to 8 MB) in which the executable starts and refuses a missing file
  long lo = 0, hi = 4L << 20;  // KB
  ASSERT_EQ(under_limit(hi, "prepare " + (dir / "absent.nii").string() + " --label 1 --particles 100" + out).code, 2);
  while (hi - lo > 8192) {
    const long mid = (lo + hi) / 2;
    (under_limit(mid, "prepare " + (dir / "absent.nii").string() + " --label 1 --particles 100" + out).code == 2 ? hi : lo) = mid;
  }
  const long limit = hi + 100 * 1024;
  std::printf("  the executable needs %ld MB of address space to start; the limit is %ld MB\n", hi / 1024, limit / 1024);

  auto put = [](std::string& h, std::size_t at, auto value) { std::memcpy(h.data() + at, &value, sizeof value); };
  auto nifti1 = [&](std::int16_t n) {
    std::string h(352, '\0');
    put(h, 0, std::int32_t{348});
    put(h, 40, std::int16_t{3}), put(h, 42, n), put(h, 44, n), put(h, 46, n), put(h, 48, std::int16_t{1}), put(h, 50, std::int16_t{1});
    put(h, 70, std::int16_t{2}), put(h, 72, std::int16_t{8});
    for (int k = 0; k < 4; ++k) put(h, 76 + 4 * k, 1.0f);
    put(h, 108, 352.0f);
    std::memcpy(h.data() + 344, "n+1", 4);
    return h;
  };
  std::ofstream(dir / "huge.nii", std::ios::binary) << nifti1(32767);
  std::ofstream(dir / "short.nii", std::ios::binary) << nifti1(1000) + std::string(10, '\1');
  std::ofstream(dir / "sizes.nhdr", std::ios::binary) << "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4294967296 4294967296 1\nencoding: raw\nspacings: 1 1 1\n\n";
  std::ofstream(dir / "zero.nhdr", std::ios::binary) << "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\nspacings: 1 1 1\ndata file: /dev/zero\n\n";
  std::ofstream(dir / "sizes.mhd", std::ios::binary)
      << "ObjectType = Image\nNDims = 3\nDimSize = 4294967296 4294967296 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
  {
    std::string stl(84, '\0');
    put(stl, 80, std::uint32_t{1u << 31});
    std::ofstream(dir / "huge.stl", std::ios::binary) << stl;
  }
  std::ofstream(dir / "huge.ply", std::ios::binary)
      << "ply\nformat ascii 1.0\nelement vertex 2000000000\nproperty float x\nproperty float y\nproperty float z\n"
         "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  std::ofstream(dir / "huge.off", std::ios::binary) << "OFF\n2000000000 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  {
    const fs::path slices = fs::path(LAPSPH_SOURCE_DIR) / "tests/data/totalseg-ct-dicom/slices";
    std::string slice = slurp_bytes(fs::directory_iterator(slices)->path());
    for (const char* tag : {"\x28\x00\x10\x00US\x02\x00", "\x28\x00\x11\x00US\x02\x00"}) {  // Rows, Columns (explicit VR)
      const std::size_t at = slice.find(std::string(tag, 8));
      ASSERT_NE(at, std::string::npos);
      put(slice, at + 8, std::uint16_t{65535});
    }
    fs::create_directories(dir / "dicom");
    std::ofstream(dir / "dicom" / "slice.dcm", std::ios::binary) << slice;
    // the same slice's first JPEG 2000 fragment claiming 3.75 GB (GDCM would allocate and zero it)
    std::string fragment = slurp_bytes(fs::directory_iterator(slices)->path());
    const std::size_t at = fragment.find(std::string("\xe0\x7f\x10\x00OB\x00\x00\xff\xff\xff\xff", 12));
    ASSERT_NE(at, std::string::npos);
    put(fragment, at + 24, std::uint32_t{0xf0000000u});
    fs::create_directories(dir / "dicom_fragment");
    std::ofstream(dir / "dicom_fragment" / "slice.dcm", std::ios::binary) << fragment;
  }
  struct Case { std::string file, args, field; };
  const Case cases[] = {{"huge.nii", " --label 1 --particles 100", "dim"},
                        {"short.nii", " --label 1 --particles 100", "dim"},
                        {"sizes.nhdr", " --label 1 --particles 100", "sizes"},
                        {"zero.nhdr", " --label 1 --particles 100", "data file"},
                        {"sizes.mhd", " --label 1 --particles 100", "DimSize"},
                        {"huge.stl", " --particles 100", "triangle count"},
                        {"huge.ply", " --particles 100", "element vertex"},
                        {"huge.off", " --particles 100", "vertex count"},
                        {"dicom", " --label 1 --particles 100", "Rows/Columns"},
                        {"dicom_fragment", " --label 1 --particles 100", "(7FE0,0010)"}};
  for (const Case& c : cases) {
    const auto t0 = std::chrono::steady_clock::now();
    const Result r = under_limit(limit, "prepare " + (dir / c.file).string() + c.args + out);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("  %-10s exit %d in %.2f s: %s", c.file.c_str(), r.code, seconds, r.output.c_str());
    EXPECT_EQ(r.code, 2) << c.file << ": " << r.output;
    EXPECT_NE(r.output.find(c.file), std::string::npos) << "names the file: " << r.output;
    if (!c.field.empty()) {
      EXPECT_NE(r.output.find(c.field + ":"), std::string::npos) << "names the field: " << r.output;
    }
    EXPECT_EQ(r.output.find("internal error"), std::string::npos) << r.output;
  }
  fs::remove_all(dir);
}
