// Organ preparation: the pipeline on the real label map, model files (round trip, corruption and
// truncation refused by section), the content-hash cache, scenes that reference a model file or a
// mesh, and the progress bar.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "lapsph/app/scene_json.h"
#include "lapsph/build/build_model.h"
#include "lapsph/organ/prepare.h"
#include "lapsph/app/progress.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

const std::string kAssets = std::string(LAPSPH_SOURCE_DIR) + "/assets";
const std::string kLabels = kAssets + "/data/totalseg/example_seg_fast_force_split.nii.gz";

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("lapsph_test_prepare_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

OrganRecipe liver_recipe(long long particles = 3000, long long triangles = 5000) {
  OrganRecipe r;
  r.source.file = kLabels;
  r.source.label = 5;
  r.particles = particles;
  r.triangles = triangles;
  return r;
}

std::string bytes_of(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

}  // namespace

// Issue: liver and kidney volumes equal their label voxel volumes within 2 %; surfaces are closed.
TEST(Prepare, LiverAndKidneyFromTheLabelMap) {
  for (int label : {5, 2}) {
    OrganRecipe r = liver_recipe();
    r.source.label = label;
    auto o = prepare_organ(r, "t", "bodies[0]");
    ASSERT_TRUE(o) << o.error().what();
    double sum = 0;
    for (double v : o->volumes) sum += v;
    const double voxels = static_cast<double>(label == 5 ? 41692 : 7134) * 27e-9;  // 3 mm voxels
    std::printf("  label %d: %zu particles, %.1f mL of %.1f mL; surface %zu triangles enclosing %.1f mL\n", label, o->points.size(), sum * 1e6,
                voxels * 1e6, o->surface.triangles.size(), o->surface.enclosed_volume() * 1e6);
    EXPECT_EQ(o->organ_voxels * 27e-9, voxels);
    EXPECT_NEAR(sum, voxels, 0.02 * voxels);
    EXPECT_EQ(o->surface.open_or_inconsistent_edges(), 0) << "closed and consistently oriented";
    EXPECT_GT(o->surface.enclosed_volume(), 0.0) << "outward";
    EXPECT_NEAR(o->surface.enclosed_volume(), voxels, 0.02 * voxels);
    EXPECT_LE(static_cast<long long>(o->surface.triangles.size()), r.triangles);
    ASSERT_EQ(o->skin.begin.size(), o->surface.vertices.size() + 1);
    // a vertex beyond h of every particle binds to its nearest ones: rare with h = 2 spacings
    EXPECT_LT(o->skin.fallback_vertices, 0.01 * static_cast<double>(o->surface.vertices.size()));
    for (std::size_t vtx = 0; vtx + 1 < o->skin.begin.size(); ++vtx) {
      double total = 0;
      for (std::int32_t k = o->skin.begin[vtx]; k < o->skin.begin[vtx + 1]; ++k) total += o->skin.weight[static_cast<std::size_t>(k)];
      ASSERT_NEAR(total, 1.0, 1e-12) << "vertex " << vtx << ": the weights are normalised";
    }
  }
}

TEST(Prepare, ModelFileRoundTripsExactly) {
  const fs::path dir = scratch("roundtrip");
  auto o = prepare_organ(liver_recipe(), "t", "x");
  ASSERT_TRUE(o);
  const std::string file = (dir / "liver.lapm").string();
  ASSERT_TRUE(write_prepared(file, *o));
  auto back = read_prepared(file);
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_EQ(back->recipe, o->recipe);
  EXPECT_NE(back->recipe.find("label=5"), std::string::npos) << "the parameters are recorded: " << back->recipe;
  EXPECT_NE(back->recipe.find("example_seg_fast_force_split.nii.gz"), std::string::npos) << "and the source";
  EXPECT_EQ(back->source_digest, o->source_digest);
  EXPECT_EQ(back->points, o->points);
  EXPECT_EQ(back->volumes, o->volumes);
  EXPECT_EQ(back->surface.vertices, o->surface.vertices);
  EXPECT_EQ(back->surface.triangles, o->surface.triangles);
  EXPECT_EQ(back->skin.begin, o->skin.begin);
  EXPECT_EQ(back->skin.particle, o->skin.particle);
  EXPECT_EQ(back->skin.weight, o->skin.weight);
  EXPECT_EQ(back->organ_volume, o->organ_volume);
  EXPECT_EQ(back->spacing, o->spacing);
}

TEST(Prepare, CorruptTruncatedAndForeignModelFilesAreRefused) {
  const fs::path dir = scratch("corrupt");
  auto o = prepare_organ(liver_recipe(1000, 1000), "t", "x");
  ASSERT_TRUE(o);
  const fs::path good = dir / "good.lapm";
  ASSERT_TRUE(write_prepared(good.string(), *o));
  const std::string bytes = bytes_of(good);
  {
    std::string flipped = bytes;
    flipped[bytes.size() / 2] ^= 0x10;
    std::ofstream(dir / "flipped.lapm", std::ios::binary) << flipped;
    auto r = read_prepared((dir / "flipped.lapm").string());
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().path, "checksum");
    EXPECT_NE(r.error().what().find("flipped.lapm"), std::string::npos);
  }
  for (std::size_t keep : {bytes.size() - 1, bytes.size() / 3, std::size_t{20}, std::size_t{5}}) {
    std::ofstream(dir / "cut.lapm", std::ios::binary) << bytes.substr(0, keep);
    auto r = read_prepared((dir / "cut.lapm").string());
    ASSERT_FALSE(r) << keep;
    EXPECT_TRUE(r.error().message.find("truncated") != std::string::npos || r.error().path == "checksum" || r.error().path == "magic")
        << r.error().what();
  }
  std::ofstream(dir / "scene.lapm") << "{\"format\": \"lapsph-scene\"}";
  auto foreign = read_prepared((dir / "scene.lapm").string());
  ASSERT_FALSE(foreign);
  EXPECT_EQ(foreign.error().path, "magic");
  EXPECT_FALSE(read_prepared((dir / "none.lapm").string()));
  // a file past the 4 GiB a model file may hold is refused before it is read (sparse: no disk used),
  // and so is one of that size that is not a model file
  for (const bool magic : {true, false}) {
    const fs::path big = dir / "big.lapm";
    std::ofstream(big, std::ios::binary) << (magic ? bytes.substr(0, 13) : std::string("not a model\n"));
    fs::resize_file(big, std::uintmax_t{5} << 30);
    auto r = read_prepared(big.string());
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().kind, ErrorKind::kBadInput);
    if (magic) {
      EXPECT_NE(r.error().message.find("5368709120 bytes, more than a model file may hold (4 GiB"), std::string::npos) << r.error().what();
    } else {
      EXPECT_EQ(r.error().path, "magic") << r.error().what();
    }
    fs::remove(big);
  }
  EXPECT_FALSE(write_prepared((dir / "no" / "such" / "dir.lapm").string(), *o)) << "an unwritable path is an error, not a crash";
}

// A second preparation of the same source and recipe comes from the cache; a changed parameter or a
// changed source file is prepared afresh.
TEST(Prepare, CacheHitsOnTheSameContentAndMissesOnAChange) {
  const fs::path dir = scratch("cache");
  const fs::path copy = dir / "labels.nii.gz";
  fs::copy_file(kLabels, copy);
  OrganRecipe r = liver_recipe(1000, 1000);
  r.source.file = copy.string();
  const std::string cache = (dir / "cache").string();
  bool hit = true;
  auto first = prepare_cached(r, cache, "t", "x", {}, &hit);
  ASSERT_TRUE(first) << first.error().what();
  EXPECT_FALSE(hit);
  auto second = prepare_cached(r, cache, "t", "x", {}, &hit);
  ASSERT_TRUE(second);
  EXPECT_TRUE(hit);
  EXPECT_EQ(second->points, first->points);
  r.particles = 1200;
  auto other = prepare_cached(r, cache, "t", "x", {}, &hit);
  ASSERT_TRUE(other);
  EXPECT_FALSE(hit) << "a changed parameter";
  // the same name, other content: one liver voxel relabelled
  auto labels = read_volume(kLabels);
  ASSERT_TRUE(labels);
  *std::find(labels->values.begin(), labels->values.end(), 5.0f) = 0.0f;
  ASSERT_TRUE(write_nifti(copy.string(), *labels, 2));
  auto changed = prepare_cached(r, cache, "t", "x", {}, &hit);
  ASSERT_TRUE(changed) << changed.error().what();
  EXPECT_FALSE(hit) << "a changed source file";
  EXPECT_EQ(changed->organ_voxels, other->organ_voxels - 1);
  // a corrupt cache entry is prepared again, not trusted
  for (const auto& e : fs::directory_iterator(cache)) {
    std::string b = bytes_of(e.path());
    b[b.size() / 2] ^= 1;
    std::ofstream(e.path(), std::ios::binary) << b;
  }
  auto again = prepare_cached(r, cache, "t", "x", {}, &hit);
  ASSERT_TRUE(again);
  EXPECT_FALSE(hit);
  EXPECT_EQ(again->points, changed->points);
}

TEST(Prepare, ScenesReferenceModelFilesAndMeshes) {
  const fs::path dir = scratch("scene");
  auto o = prepare_organ(liver_recipe(2000, 2000), "t", "x");
  ASSERT_TRUE(o);
  ASSERT_TRUE(write_prepared((dir / "liver.lapm").string(), *o));
  fs::copy_file(std::string(LAPSPH_SOURCE_DIR) + "/tests/data/openhelp/Kidney_right.stl", dir / "kidney.stl");
  const std::string text = R"({"format": "lapsph-scene", "version": 1,
    "materials": {"liver": {"model": "organ_paper", "preset": "liver"}},
    "bodies": [{"name": "liver", "material": "liver", "model": "liver.lapm"},
               {"name": "kidney", "material": "liver", "mesh": {"file": "kidney.stl", "scale": 0.001}, "particles": 1500,
                "surface": {"triangles": 2000}}]})";
  auto scene = parse_scene(text, (dir / "s.json").string());
  ASSERT_TRUE(scene) << scene.error().what();
  BuildLimits limits;
  limits.cache_dir = (dir / "cache").string();
  auto m = build_scene(*scene, limits);
  ASSERT_TRUE(m) << m.error().what();
  ASSERT_EQ(m->model.bodies.size(), 2u);
  EXPECT_EQ(m->model.bodies[0].count, static_cast<std::int32_t>(o->points.size()));
  EXPECT_EQ(m->config.bodies[0].surface.triangles.size(), o->surface.triangles.size());
  EXPECT_EQ(std::vector<Vec3>(m->model.rest_position.begin(), m->model.rest_position.begin() + m->model.bodies[0].count), o->points);
  EXPECT_NEAR(m->config.bodies[1].sampled_volume, 190.7e-6, 0.02 * 190.7e-6) << "the kidney mesh's 191 mL";
  EXPECT_LE(m->config.bodies[1].surface.triangles.size(), 2000u);
  EXPECT_EQ(m->config.bodies[1].surface.open_or_inconsistent_edges(), 0);
  // a model file that is not there names the scene field
  auto bad = parse_scene(R"({"format": "lapsph-scene", "version": 1, "materials": {"l": {"model": "organ_paper", "preset": "liver"}},
    "bodies": [{"name": "a", "material": "l", "model": "none.lapm"}]})", (dir / "s.json").string());
  ASSERT_TRUE(bad);
  auto fails = build_model(*bad, limits);
  ASSERT_FALSE(fails);
  EXPECT_EQ(fails.error().path, "bodies[0].model");
  EXPECT_NE(fails.error().message.find("no such model file"), std::string::npos) << fails.error().what();
}

// Issue bad input: an empty mask, from a window that holds no voxel or an opening that erodes
// everything, is refused with the field.
TEST(Prepare, EmptyMasksAreRefused) {
  OrganRecipe r = liver_recipe(1000, 0);
  r.source.label.reset();
  r.source.window = WindowSelection{1000, 2000, WindowSelection::kLargest, Vec3::Zero()};
  auto none = prepare_organ(r, "s.json", "bodies[0]");
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().path, "bodies[0].volume.window");
  EXPECT_NE(none.error().message.find("empty mask"), std::string::npos) << none.error().what();
  r.source.window = WindowSelection{2, 2, WindowSelection::kLargest, Vec3::Zero()};  // the right kidney, as a window
  r.source.opening = 10;
  auto eroded = prepare_organ(r, "s.json", "bodies[0]");
  ASSERT_FALSE(eroded);
  EXPECT_EQ(eroded.error().path, "bodies[0].volume.opening");
  EXPECT_NE(eroded.error().message.find("empty mask"), std::string::npos) << eroded.error().what();
}

// Window selection with a seed picks the component under the seed: on the label map, the window
// [2, 3] holds both kidneys, and the seed at each kidney's centre picks that kidney alone.
TEST(Prepare, WindowAndSeedPickOneComponent) {
  auto v = read_volume(kLabels);
  ASSERT_TRUE(v);
  for (int label : {2, 3}) {
    auto kidney = select_label(*v, label, "t", "x");
    ASSERT_TRUE(kidney);
    std::size_t first = 0;  // a voxel of the kidney (its centroid may lie outside the curved organ)
    while (!kidney->inside[first]) ++first;
    const auto n = static_cast<std::int64_t>(first);
    const Vec3 seed = v->position(static_cast<double>(n % v->dims[0]), static_cast<double>((n / v->dims[0]) % v->dims[1]),
                                  static_cast<double>(n / (v->dims[0] * v->dims[1])));
    WindowSelection w{2, 3, WindowSelection::kSeed, seed};
    auto picked = select_window(*v, w, "t", "x");
    ASSERT_TRUE(picked) << picked.error().what();
    EXPECT_EQ(picked->voxels, kidney->voxels) << "label " << label;
  }
  WindowSelection largest{2, 3, WindowSelection::kLargest, Vec3::Zero()};
  auto big = select_window(*v, largest, "t", "x");
  ASSERT_TRUE(big);
  EXPECT_EQ(big->voxels, 7134) << "the right kidney is the larger";
  WindowSelection all{2, 3, WindowSelection::kAll, Vec3::Zero()};
  auto both = select_window(*v, all, "t", "x");
  ASSERT_TRUE(both);
  EXPECT_EQ(both->voxels, 7134 + 5090);
}

// Morphological clean-up: an opening removes a one-voxel speck and keeps the bulk; a closing fills a
// one-voxel hole.
TEST(Prepare, OpeningRemovesSpecksAndClosingFillsHoles) {
  Volume v;
  v.dims = {20, 20, 20};
  v.linear = Mat3(Vec3::Constant(1e-3).asDiagonal());
  v.values.assign(8000, 0.0f);
  for (int k = 4; k < 16; ++k)
    for (int j = 4; j < 16; ++j)
      for (int i = 4; i < 16; ++i) v.values[static_cast<std::size_t>(v.index(i, j, k))] = 1;
  v.values[static_cast<std::size_t>(v.index(10, 10, 10))] = 0;  // a hole
  v.values[static_cast<std::size_t>(v.index(1, 1, 1))] = 1;     // a speck
  auto m = select_label(v, 1, "t", "x");
  ASSERT_TRUE(m);
  EXPECT_EQ(m->voxels, 12 * 12 * 12 - 1 + 1);
  OrganMask opened = *m;
  ASSERT_TRUE(clean_mask(opened, 1, 0, "t", "x"));
  EXPECT_FALSE(opened.inside[static_cast<std::size_t>(v.index(1, 1, 1))]) << "the speck is gone";
  EXPECT_TRUE(opened.inside[static_cast<std::size_t>(v.index(8, 8, 8))]) << "the bulk stays";
  OrganMask closed = *m;
  ASSERT_TRUE(clean_mask(closed, 0, 1, "t", "x"));
  EXPECT_TRUE(closed.inside[static_cast<std::size_t>(v.index(10, 10, 10))]) << "the hole is filled";
  EXPECT_EQ(closed.voxels, 12 * 12 * 12 + 1) << "and nothing else changes";
}

TEST(Progress, DrawsOnATerminalAndStaysQuietOtherwise) {
  const fs::path dir = scratch("progress");
  {
    std::FILE* f = std::fopen((dir / "quiet.txt").string().c_str(), "w");
    ProgressBar bar(f, "liver");  // a file is not a terminal
    EXPECT_FALSE(bar.drawing());
    bar.update("sampling", 0.5);
    bar.finish();
    std::fclose(f);
  }
  EXPECT_EQ(fs::file_size(dir / "quiet.txt"), 0u);
  {
    std::FILE* f = std::fopen((dir / "drawn.txt").string().c_str(), "w");
    ProgressBar bar(f, "liver", true);  // as on a terminal
    bar.update("sampling", 0.5);
    bar.finish();
    std::fclose(f);
  }
  const std::string drawn = bytes_of(dir / "drawn.txt");
  EXPECT_NE(drawn.find("liver [###############"), std::string::npos) << drawn;
  EXPECT_NE(drawn.find(" 50% sampling"), std::string::npos) << drawn;
  EXPECT_EQ(drawn.back(), '\r') << "the bar clears its line when done";
}

// A crop keeps the organ's voxels whose centres lie in the box: every particle lies in the box (to
// half a lattice cell, where a particle stands, plus half a 3 mm voxel), the volume is the kept voxels', the recipe (and so the cache key)
// names the box, and a box that misses the organ is refused, naming the field.
TEST(Prepare, CropKeepsOnlyTheBoxAndChangesTheCacheKey) {
  OrganRecipe whole = liver_recipe(0, 0);
  whole.particles = 0, whole.spacing = 0.005;
  OrganRecipe tip = whole;
  const Vec3 lo(0.095, 0.14, 0.295), hi(0.15, 0.23, 0.35);
  tip.source.crop = OrganSource::Box{lo, hi};
  auto full = prepare_organ(whole, "s.json", "bodies[0]");
  auto cut = prepare_organ(tip, "s.json", "bodies[0]");
  ASSERT_TRUE(full && cut) << (full ? cut.error().what() : full.error().what());
  std::printf("  crop: %lld of %lld voxels, %zu particles\n", static_cast<long long>(cut->organ_voxels), static_cast<long long>(full->organ_voxels),
              cut->points.size());
  EXPECT_GT(cut->organ_voxels, 1000) << "the tip is in the box";
  EXPECT_LT(cut->organ_voxels, full->organ_voxels / 5) << "and the rest of the liver is not";
  EXPECT_EQ(cut->organ_volume, static_cast<double>(cut->organ_voxels) * 27e-9);
  for (const Vec3& p : cut->points) {
    const double slack = 0.5 * whole.spacing + 0.0015;
    ASSERT_TRUE((p.array() >= lo.array() - slack).all() && (p.array() <= hi.array() + slack).all()) << p.transpose();
  }
  EXPECT_NE(tip.describe(), whole.describe());
  EXPECT_NE(tip.describe().find("crop="), std::string::npos);
  OrganRecipe miss = whole;
  miss.source.crop = OrganSource::Box{Vec3(1, 1, 1), Vec3(1.1, 1.1, 1.1)};
  auto none = prepare_organ(miss, "s.json", "bodies[0]");
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().path, "bodies[0].volume.crop") << none.error().what();
}
