// Volumes: the NIfTI reader on the real TotalSegmentator label map, label selection, organ volumes
// and particle sampling at three levels of detail, and bad input.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "lapsph/app/scene_json.h"
#include "lapsph/build/build_model.h"
#include "lapsph/organ/volume.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

const std::string kLabels = std::string(LAPSPH_SOURCE_DIR) + "/assets/data/totalseg/example_seg_fast_force_split.nii.gz";

fs::path scratch_dir() {
  fs::path d = fs::temp_directory_path() / ("lapsph-volume-" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

}  // namespace

// The header as documented in the data's SOURCE.md: 122 x 101 x 112 voxels of 3 mm, sform
// x = 3 i - 177.956, y = 3 j + 11.319, z = 3 k + 94.302 (mm, RAS+).
TEST(Nifti, ReadsTheTotalSegmentatorLabelMap) {
  auto v = read_nifti(kLabels);
  ASSERT_TRUE(v.ok()) << v.error().what();
  EXPECT_EQ(v->dims, (std::array<std::int64_t, 3>{122, 101, 112}));
  EXPECT_NEAR(v->voxel_volume(), 27e-9, 1e-15);
  EXPECT_NEAR(v->origin.x(), -0.177956, 1e-6) << "srow is float32: 1e-5 mm resolution at 178 mm";
  EXPECT_NEAR(v->origin.y(), 0.011319, 1e-6);
  EXPECT_NEAR(v->origin.z(), 0.094302, 1e-6);
  EXPECT_NEAR(v->position(1, 0, 0).x() - v->origin.x(), 0.003, 1e-9);
}

// Voxel counts from the data's documentation (counted there with Python over every voxel).
TEST(Organs, LiverAndKidneyVoxelVolumes) {
  auto v = read_nifti(kLabels);
  ASSERT_TRUE(v.ok());
  const struct { int label; std::int64_t voxels; } organs[] = {{5, 41692}, {2, 7134}, {3, 5090}};
  for (const auto& o : organs) {
    auto m = select_label(*v, o.label, "scene.json", "bodies[0].volume.label");
    ASSERT_TRUE(m.ok()) << m.error().what();
    EXPECT_EQ(m->voxels, o.voxels) << "label " << o.label;
    EXPECT_NEAR(m->volume_m3, o.voxels * 27e-9, 1e-12);
    std::printf("  label %d: %lld voxels, %.1f mL\n", o.label, static_cast<long long>(m->voxels), m->volume_m3 * 1e6);
  }
}

// Paper Sec. 2: particles at several levels of detail whose volumes sum to the organ's voxel volume
// within 2 %, the issue's bar (the coverage estimate at two or more sub-samples per voxel is what
// remains), with particle counts within 10 % of the target (the half-covered-cell rule sets them).
TEST(Organs, ParticlesAtThreeLevelsOfDetailKeepTheVolume) {
  auto v = read_nifti(kLabels);
  ASSERT_TRUE(v.ok());
  for (int label : {5, 2}) {
    auto m = select_label(*v, label, "s.json", "x");
    ASSERT_TRUE(m.ok());
    std::size_t previous = 0;
    for (int target : {1000, 3000, 10000}) {
      const double dx = std::cbrt(m->volume_m3 / target);
      const MaskSample sample = sample_mask(*m, dx);
      const std::vector<Vec3>& p = sample.points;
      double sampled = 0;
      for (double vol : sample.volumes) sampled += vol;
      const double err = sampled / m->volume_m3 - 1;
      std::printf("  label %d, target %d: spacing %.2f mm, %zu particles, volume error %+.2f %%\n", label, target, dx * 1e3, p.size(), 100 * err);
      EXPECT_LT(std::abs(err), 0.02);
      EXPECT_NEAR(static_cast<double>(p.size()), target, 0.10 * target);
      EXPECT_GT(p.size(), previous);
      previous = p.size();
      int outside = 0;  // a particle's cell must overlap the organ's bounds by at least half a cell
      for (const Vec3& x : p) outside += !((x.array() >= m->lo.array() - dx / 2).all() && (x.array() <= m->hi.array() + dx / 2).all());
      EXPECT_EQ(outside, 0);
    }
    EXPECT_EQ(sample_mask(*m, 0.006).points, sample_mask(*m, 0.006).points) << "deterministic";
    EXPECT_EQ(sample_mask(*m, 0.006).volumes, sample_mask(*m, 0.006).volumes);
  }
}

// Near-surface refinement: the layer within one coarse cell of the surface has eight times the
// particle density, the deep interior keeps the coarse spacing, and the volumes still sum to the
// organ's within 2 %.
TEST(Organs, NearSurfaceRefinementIsDenserAtTheSurfaceAndKeepsTheVolume) {
  auto v = read_nifti(kLabels);
  ASSERT_TRUE(v.ok());
  auto m = select_label(*v, 5, "s.json", "x");
  ASSERT_TRUE(m.ok());
  const double dx = std::cbrt(m->volume_m3 / 3000);
  const MaskSample uniform = sample_mask(*m, dx), refined = sample_mask(*m, dx, true);
  double sampled = 0;
  for (double vol : refined.volumes) sampled += vol;
  // particles per unit volume in the surface layer (within dx of a voxel outside, along an axis) and
  // in the deep interior (a cube of half-width 2 dx around it, sampled every other voxel, is all
  // inside); refined cells reach at most about 1.5 dx in, so neither mixes
  auto densities = [&](const MaskSample& s) {
    const Volume& vol = *m->volume;
    const Mat3 to_index = vol.linear.inverse();
    auto reaches_outside = [&](const Vec3& f, double distance) {
      const int reach = static_cast<int>(std::ceil(distance / vol.spacing().minCoeff()));
      for (int d = -reach; d <= reach; ++d)
        for (int a = 0; a < 3; ++a) {
          Vec3 q = f;
          q[a] += d;
          if (!m->contains(vol.position(q.x(), q.y(), q.z()))) return true;
        }
      return false;
    };
    auto deep_inside = [&](const Vec3& f, double distance) {
      const int reach = static_cast<int>(std::ceil(distance / vol.spacing().minCoeff()));
      for (int c = -reach; c <= reach; c += 2)
        for (int b = -reach; b <= reach; b += 2)
          for (int a = -reach; a <= reach; a += 2)
            if (!m->contains(vol.position(f.x() + a, f.y() + b, f.z() + c))) return false;
      return true;
    };
    double near = 0, deep = 0, near_volume = 0, deep_volume = 0;
    for (std::size_t p = 0; p < s.points.size(); ++p) {
      const Vec3 f = to_index * (s.points[p] - vol.origin);
      if (reaches_outside(f, dx)) near += 1, near_volume += s.volumes[p];
      else if (deep_inside(f, 2 * dx)) deep += 1, deep_volume += s.volumes[p];
    }
    return std::pair<double, double>{near / near_volume, deep / deep_volume};
  };
  const auto [u_near, u_deep] = densities(uniform);
  const auto [r_near, r_deep] = densities(refined);
  std::printf("  liver at %.2f mm: uniform %zu particles, refined %zu; per mL near the surface %.2f -> %.2f, deep %.2f -> %.2f; volume %+.2f %%\n",
              dx * 1e3, uniform.points.size(), refined.points.size(), u_near * 1e-6, r_near * 1e-6, u_deep * 1e-6, r_deep * 1e-6,
              100 * (sampled / m->volume_m3 - 1));
  EXPECT_LT(std::abs(sampled / m->volume_m3 - 1), 0.02);
  EXPECT_GT(r_near, 4.0 * u_near) << "the surface layer is refined (8x in full cells, less where cells are cut)";
  EXPECT_NEAR(r_deep, u_deep, 0.5 * u_deep) << "the deep interior keeps the coarse spacing";
  EXPECT_EQ(sample_mask(*m, dx, true).points, refined.points) << "deterministic";
}

TEST(Organs, AbsentLabelListsTheLabelsPresent) {
  auto v = read_nifti(kLabels);
  ASSERT_TRUE(v.ok());
  auto m = select_label(*v, 250, "scenes/s.json", "bodies[0].volume.label");
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error().file, "scenes/s.json");
  EXPECT_EQ(m.error().path, "bodies[0].volume.label");
  EXPECT_NE(m.error().message.find("label 250 is not in"), std::string::npos);
  EXPECT_NE(m.error().message.find("labels present: 0, 1, 2, 3"), std::string::npos) << m.error().message;
}

TEST(Nifti, RoundTripThroughTheWriterKeepsGeometryAndValues) {
  Volume v;
  v.dims = {5, 4, 3};
  v.linear = Mat3(Vec3(0.002, 0.0015, 0.004).asDiagonal());
  v.linear(0, 1) = 0.0005;
  v.origin = Vec3(-0.1, 0.02, 0.3);
  for (int i = 0; i < 60; ++i) v.values.push_back(static_cast<float>(i % 7));
  const fs::path dir = scratch_dir();
  for (const char* name : {"a.nii", "a.nii.gz"}) {
    ASSERT_TRUE(write_nifti((dir / name).string(), v, 4).ok());
    auto r = read_nifti((dir / name).string());
    ASSERT_TRUE(r.ok()) << r.error().what();
    EXPECT_EQ(r->dims, v.dims);
    EXPECT_LT((r->linear - v.linear).norm(), 1e-9);
    EXPECT_LT((r->origin - v.origin).norm(), 1e-9);
    EXPECT_EQ(r->values, v.values);
  }
  fs::remove_all(dir);
}

TEST(Nifti, TruncatedGzipIsRefused) {
  const fs::path dir = scratch_dir();
  std::ifstream in(kLabels, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::ofstream(dir / "cut.nii.gz", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  auto r = read_nifti((dir / "cut.nii.gz").string());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().kind, ErrorKind::kBadInput);
  EXPECT_NE(r.error().message.find("truncated"), std::string::npos) << r.error().what();
  std::ofstream(dir / "tiny.nii.gz", std::ios::binary) << bytes.substr(0, 40);
  EXPECT_FALSE(read_nifti((dir / "tiny.nii.gz").string()).ok());
  fs::remove_all(dir);
}

TEST(Nifti, ZeroOrNegativeSpacingIsRefused) {
  Volume v;
  v.dims = {2, 2, 2};
  v.linear = Mat3(Vec3(0.001, 0.001, 0.001).asDiagonal());
  v.values.assign(8, 1.0f);
  const fs::path dir = scratch_dir();
  ASSERT_TRUE(write_nifti((dir / "v.nii").string(), v, 2).ok());
  // pixdim[2] lives at byte 76 + 4 * 2
  for (float bad : {0.0f, -1.0f}) {
    std::fstream f(dir / "v.nii", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(84);
    f.write(reinterpret_cast<const char*>(&bad), 4);
    f.close();
    auto r = read_nifti((dir / "v.nii").string());
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().path, "pixdim[2]");
    EXPECT_NE(r.error().message.find("expected a positive voxel size in mm"), std::string::npos) << r.error().what();
  }
  fs::remove_all(dir);
}

TEST(Nifti, NotANiftiFile) {
  const fs::path dir = scratch_dir();
  std::ofstream(dir / "x.nii") << std::string(400, 'x');
  auto r = read_nifti((dir / "x.nii").string());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().path, "sizeof_hdr");
  EXPECT_FALSE(read_nifti((dir / "missing.nii").string()).ok());
  fs::remove_all(dir);
}

namespace {

std::string organ_scene(const std::string& body_extra, const std::string& volume = R"({"file": "data/totalseg/example_seg_fast_force_split.nii.gz", "label": 5})") {
  return R"({"format": "lapsph-scene", "version": 1,
    "materials": {"liver": {"model": "organ_paper", "preset": "liver"}},
    "bodies": [{"name": "liver", "material": "liver", "volume": )" + volume + body_extra + "}]}";
}

// Scene paths are relative to the scene file: parse as if the scene sat in assets/.
const std::string kSceneFile = std::string(LAPSPH_SOURCE_DIR) + "/assets/organ.json";

Expected<BuiltScene> build_organ(const std::string& text) {
  auto scene = parse_scene(text, kSceneFile);
  if (!scene) return scene.error();
  return build_scene(*scene);
}

}  // namespace

TEST(OrganBodies, SceneBodyFromALabelMapKeepsTheOrganVolume) {
  auto m = build_organ(organ_scene(R"(, "particles": 3000)"));
  ASSERT_TRUE(m.ok()) << m.error().what();
  const BodyModel& b = m->model.bodies[0];
  const BodyInfo& info = m->config.bodies[0];
  std::printf("  liver body: %d particles at %.2f mm, volume %.1f mL of %.1f mL\n", b.count, b.spacing * 1e3, info.sampled_volume * 1e6,
              41692 * 27e-3);
  EXPECT_NEAR(b.count, 3000, 300);
  EXPECT_NEAR(info.sampled_volume, 41692 * 27e-9, 0.02 * 41692 * 27e-9);
  EXPECT_NEAR(info.mass, 1060 * info.sampled_volume, 1e-12);
  EXPECT_TRUE(m->config.stage_built("elasticity"));
}

TEST(OrganBodies, BadOrganInputNamesTheField) {
  auto missing = build_organ(organ_scene(R"(, "spacing": 0.01)", R"({"file": "data/none.nii.gz", "label": 5})"));
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().path, "bodies[0].volume.file");
  EXPECT_NE(missing.error().message.find("no such file"), std::string::npos) << missing.error().what();

  auto absent = build_organ(organ_scene(R"(, "spacing": 0.01)", R"({"file": "data/totalseg/example_seg_fast_force_split.nii.gz", "label": 250})"));
  ASSERT_FALSE(absent.ok());
  EXPECT_EQ(absent.error().path, "bodies[0].volume.label");
  EXPECT_NE(absent.error().message.find("labels present"), std::string::npos);

  auto neither = parse_scene(organ_scene(""), kSceneFile);
  ASSERT_FALSE(neither.ok());
  EXPECT_NE(neither.error().message.find("exactly one of \"spacing\""), std::string::npos) << neither.error().what();

  auto both = parse_scene(organ_scene(R"(, "spacing": 0.01, "shape": {"type": "sphere", "center": [0, 0, 0], "radius": 0.1})"), kSceneFile);
  ASSERT_FALSE(both.ok());
  EXPECT_NE(both.error().message.find("exactly one of \"shape\""), std::string::npos) << both.error().what();
}

// NRRD: the real label map rewritten as NRRD in LPS space (as ITK and Slicer write it), raw and
// gzip-encoded, must land in the same RAS patient frame as the NIfTI it came from.
#include <zlib.h>

namespace {

std::string gzip_bytes(const std::string& raw, const fs::path& scratch) {
  const std::string tmp = (scratch / "payload.gz").string();
  gzFile g = gzopen(tmp.c_str(), "wb6");
  gzwrite(g, raw.data(), static_cast<unsigned>(raw.size()));
  gzclose(g);
  std::ifstream in(tmp, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string nrrd_lps(const Volume& v, const std::string& encoding, const std::string& payload) {
  std::ostringstream h;
  h.precision(17);
  const Mat3 L = v.linear * 1e3;  // mm
  const Vec3 o = v.origin * 1e3;
  h << "NRRD0004\n# written by test_volume\ntype: uint8\ndimension: 3\nspace: left-posterior-superior\nsizes: " << v.dims[0] << " "
    << v.dims[1] << " " << v.dims[2] << "\nspace directions:";
  for (int c = 0; c < 3; ++c) h << " (" << -L(0, c) << "," << -L(1, c) << "," << L(2, c) << ")";
  h << "\nkinds: domain domain domain\nencoding: " << encoding << "\nspace origin: (" << -o.x() << "," << -o.y() << "," << o.z() << ")\n\n";
  return h.str() + payload;
}

}  // namespace

TEST(Nrrd, LpsLabelMapLandsWhereItsNiftiDoes) {
  auto nii = read_nifti(kLabels);
  ASSERT_TRUE(nii.ok());
  std::string raw;
  for (float x : nii->values) raw.push_back(static_cast<char>(static_cast<unsigned char>(x)));
  const fs::path dir = scratch_dir();
  for (const char* encoding : {"raw", "gzip"}) {
    const std::string payload = std::string(encoding) == "raw" ? raw : gzip_bytes(raw, dir);
    std::ofstream(dir / "labels.nrrd", std::ios::binary) << nrrd_lps(*nii, encoding, payload);
    auto nrrd = read_volume((dir / "labels.nrrd").string());
    ASSERT_TRUE(nrrd.ok()) << nrrd.error().what();
    EXPECT_EQ(nrrd->dims, nii->dims);
    EXPECT_EQ(nrrd->values, nii->values);
    const double gap = (nrrd->position(10, 20, 30) - nii->position(10, 20, 30)).norm();
    auto a = select_label(*nrrd, 5, "s", "x"), b = select_label(*nii, 5, "s", "x");
    std::printf("  NRRD (%s, LPS) vs NIfTI (RAS): voxel (10,20,30) %.2e m apart, liver %lld vs %lld voxels\n", encoding, gap,
                static_cast<long long>(a->voxels), static_cast<long long>(b->voxels));
    EXPECT_LT(gap, 1e-9);
    EXPECT_LT((a->lo - b->lo).norm() + (a->hi - b->hi).norm(), 1e-9);
  }
  fs::remove_all(dir);
}

TEST(Nrrd, BadInputNamesTheField) {
  const fs::path dir = scratch_dir();
  auto write = [&](const std::string& text) {
    std::ofstream(dir / "v.nrrd", std::ios::binary) << text;
    return read_volume((dir / "v.nrrd").string());
  };
  const std::string head = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";
  auto truncated = write(head + "spacings: 1 1 1\n\n" + std::string(5, '\1'));
  ASSERT_FALSE(truncated.ok());
  EXPECT_NE(truncated.error().message.find("truncated: expected 8 bytes"), std::string::npos) << truncated.error().what();
  auto zero = write(head + "spacings: 1 0 1\n\n" + std::string(8, '\1'));
  ASSERT_FALSE(zero.ok());
  EXPECT_EQ(zero.error().path, "spacings");
  auto badgz = write("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\nspacings: 1 1 1\n\nnot gzip");
  ASSERT_FALSE(badgz.ok());
  EXPECT_EQ(badgz.error().path, "encoding");
  auto good = write(head + "spacings: 1 2 3\n\n" + std::string(8, '\1'));
  ASSERT_TRUE(good.ok()) << good.error().what();
  EXPECT_NEAR(good->voxel_volume(), 6e-9, 1e-18);
  EXPECT_FALSE(read_volume((dir / "v.mha").string()).ok()) << "unknown formats are refused by name";
  fs::remove_all(dir);
}

// Hostile headers (a fuzzing run's findings): a header that claims more voxels than the limit, or
// more data than the file holds, is refused naming the field, before anything of the claimed size
// is allocated. Each case is checked to cost less than 100 MB (the process's peak resident size).
namespace {

long peak_rss_kb() {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return 0;
}

// A NIfTI-1 header (352 bytes: 348 and the extension flag), uint8, 1 mm voxels, with these dims.
std::string nifti1_header(std::int16_t nx, std::int16_t ny, std::int16_t nz) {
  std::string h(352, '\0');
  auto put = [&](int at, auto value) { std::memcpy(h.data() + at, &value, sizeof value); };
  put(0, std::int32_t{348});
  put(40, std::int16_t{3}), put(42, nx), put(44, ny), put(46, nz), put(48, std::int16_t{1}), put(50, std::int16_t{1});
  put(70, std::int16_t{2}), put(72, std::int16_t{8});
  for (int k = 0; k < 4; ++k) put(76 + 4 * k, 1.0f);
  put(108, 352.0f);
  std::memcpy(h.data() + 344, "n+1", 4);
  return h;
}

}  // namespace

TEST(HostileHeaders, ClaimsBeyondTheFileOrTheLimitAreRefusedByField) {
  const fs::path dir = scratch_dir();
  // made first, so that the 64 MiB the test compresses is not counted below
  const std::string bomb = gzip_bytes(std::string(64u << 20, '\1'), dir);
  const long rss0 = peak_rss_kb();
  // 32767^3 voxels claimed by a 352-byte file: past the 2^30 limit
  std::ofstream(dir / "huge.nii", std::ios::binary) << nifti1_header(32767, 32767, 32767);
  auto huge = read_nifti((dir / "huge.nii").string());
  ASSERT_FALSE(huge.ok());
  EXPECT_EQ(huge.error().kind, ErrorKind::kBadInput);
  EXPECT_EQ(huge.error().path, "dim");
  EXPECT_NE(huge.error().message.find("more than the limit"), std::string::npos) << huge.error().what();
  // 1000^3 (within the limit) claimed by an uncompressed file that holds 10 bytes of data
  std::ofstream(dir / "short.nii", std::ios::binary) << nifti1_header(1000, 1000, 1000) + std::string(10, '\1');
  auto shortfile = read_nifti((dir / "short.nii").string());
  ASSERT_FALSE(shortfile.ok());
  EXPECT_EQ(shortfile.error().path, "dim");
  EXPECT_NE(shortfile.error().message.find("but the file holds 362 bytes"), std::string::npos) << shortfile.error().what();
  // ... and by a compressed one: read in pieces, so refused as truncated without a 1 GB buffer
  {
    const std::string raw = nifti1_header(1000, 1000, 1000) + std::string(10, '\1');
    gzFile g = gzopen((dir / "short.nii.gz").string().c_str(), "wb6");
    gzwrite(g, raw.data(), static_cast<unsigned>(raw.size()));
    gzclose(g);
  }
  auto shortgz = read_nifti((dir / "short.nii.gz").string());
  ASSERT_FALSE(shortgz.ok());
  EXPECT_NE(shortgz.error().message.find("truncated: expected 1000000000 bytes"), std::string::npos) << shortgz.error().what();
  // NIfTI-2 dims whose product overflows 64 bits
  {
    std::string h(544, '\0');
    auto put = [&](int at, auto value) { std::memcpy(h.data() + at, &value, sizeof value); };
    put(0, std::int32_t{540});
    std::memcpy(h.data() + 4, "n+2", 4);
    put(12, std::int16_t{2});
    const std::int64_t dims[4] = {3, std::int64_t{1} << 62, 2, 2};
    for (int k = 0; k < 4; ++k) put(16 + 8 * k, dims[k]);
    for (int k = 0; k < 4; ++k) put(104 + 8 * k, 1.0);
    put(168, std::int64_t{544});
    std::ofstream(dir / "overflow.nii", std::ios::binary) << h;
  }
  auto overflow = read_nifti((dir / "overflow.nii").string());
  ASSERT_FALSE(overflow.ok());
  EXPECT_EQ(overflow.error().path, "dim");
  // NRRD and MetaImage sizes past 2^32, and data files that are devices
  auto nrrd = [&](const std::string& text) {
    std::ofstream(dir / "v.nhdr", std::ios::binary) << text;
    return read_volume((dir / "v.nhdr").string());
  };
  auto sizes = nrrd("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4294967296 4294967296 1\nencoding: raw\nspacings: 1 1 1\n\n");
  ASSERT_FALSE(sizes.ok());
  EXPECT_EQ(sizes.error().path, "sizes");
  auto huge_sizes = nrrd("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1e30 1 1\nencoding: raw\nspacings: 1 1 1\n\n");
  ASSERT_FALSE(huge_sizes.ok());
  EXPECT_EQ(huge_sizes.error().path, "sizes");
  auto device = nrrd("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\nspacings: 1 1 1\ndata file: /dev/zero\n\n");
  ASSERT_FALSE(device.ok());
  EXPECT_EQ(device.error().path, "data file");
  EXPECT_NE(device.error().message.find("not a regular file"), std::string::npos) << device.error().what();
  auto folder = nrrd("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\nspacings: 1 1 1\ndata file: /\n\n");
  ASSERT_FALSE(folder.ok());
  EXPECT_EQ(folder.error().path, "data file");
  std::ofstream(dir / "v.mhd", std::ios::binary) << "ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\nElementDataFile = /dev/zero\n";
  auto mhd = read_volume((dir / "v.mhd").string());
  ASSERT_FALSE(mhd.ok());
  EXPECT_EQ(mhd.error().path, "ElementDataFile");
  std::ofstream(dir / "w.mhd", std::ios::binary) << "ObjectType = Image\nNDims = 3\nDimSize = 4294967296 4294967296 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
  auto mhd_sizes = read_volume((dir / "w.mhd").string());
  ASSERT_FALSE(mhd_sizes.ok());
  EXPECT_EQ(mhd_sizes.error().path, "DimSize");
  // a gzip NRRD declaring 8 voxels whose stream inflates to 64 MiB: only the declared bytes are inflated
  {
    auto inflated = nrrd("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\nspacings: 1 1 1\n\n" + bomb);
    ASSERT_TRUE(inflated.ok()) << inflated.error().what();
    EXPECT_EQ(inflated->values.size(), 8u);
  }
  const long grown_mb = (peak_rss_kb() - rss0) / 1024;
  std::printf("  peak resident size grew by %ld MB over these files\n", grown_mb);
  EXPECT_LT(grown_mb, 100);
  fs::remove_all(dir);
}
