// Organs and instruments from closed surface meshes: read through assimp, refused when open,
// voxelised by ray parity and sampled like CT organs.
//
// Data: tests/data/openhelp/Kidney_right.stl (OpenHELP phantom via sofa_env, MIT; LICENSE.md beside it).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <iterator>

#include <filesystem>
#include <fstream>
#include <vector>

#include "lapsph/organ/isolate.h"
#include "lapsph/organ/mesh.h"
#include "lapsph/organ/volume.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

const std::string kKidney = std::string(LAPSPH_SOURCE_DIR) + "/tests/data/openhelp/Kidney_right.stl";

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / "lapsph_test_mesh";
  fs::create_directories(d);
  return d / name;
}

// A 2 x 3 x 4 cm box as OBJ, outward (or inward) faces, optionally missing its top (two triangles).
std::string box_obj(bool inward, bool open_top) {
  const double X = 20, Y = 30, Z = 40;  // mm
  std::ostringstream s;
  for (int c = 0; c < 8; ++c) s << "v " << (c & 1 ? X : 0) << " " << (c & 2 ? Y : 0) << " " << (c & 4 ? Z : 0) << "\n";
  // outward quads (1-based corner numbers)
  const int quads[6][4] = {{1, 3, 4, 2}, {5, 6, 8, 7}, {1, 2, 6, 5}, {3, 7, 8, 4}, {1, 5, 7, 3}, {2, 4, 8, 6}};
  for (int q = 0; q < 6; ++q) {
    if (open_top && q == 1) continue;
    int a = quads[q][0], b = quads[q][1], c = quads[q][2], d = quads[q][3];
    if (inward) std::swap(b, d);
    s << "f " << a << " " << b << " " << c << "\nf " << a << " " << c << " " << d << "\n";
  }
  return s.str();
}

}  // namespace

TEST(Mesh, ClosedBoxInObjAndPlyReadsClosedAndOutward) {
  for (bool inward : {false, true}) {
    const fs::path obj = scratch(inward ? "inward.obj" : "box.obj");
    std::ofstream(obj) << box_obj(inward, false);
    auto mesh = read_closed_mesh(obj.string(), 1e-3);
    ASSERT_TRUE(mesh) << mesh.error().what();
    EXPECT_EQ(mesh->vertices.size(), 8u);
    EXPECT_EQ(mesh->triangles.size(), 12u);
    EXPECT_EQ(mesh->open_or_inconsistent_edges(), 0);
    EXPECT_NEAR(mesh->enclosed_volume(), 0.02 * 0.03 * 0.04, 1e-12) << "outward, in m^3, whichever way the file wound it";
  }
  // the same box as ASCII PLY
  const fs::path ply = scratch("box.ply");
  {
    std::ofstream f(ply);
    f << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
         "element face 12\nproperty list uchar int vertex_indices\nend_header\n";
    for (int c = 0; c < 8; ++c) f << (c & 1 ? 20 : 0) << " " << (c & 2 ? 30 : 0) << " " << (c & 4 ? 40 : 0) << "\n";
    std::istringstream obj(box_obj(false, false));
    for (std::string line; std::getline(obj, line);)
      if (line[0] == 'f') {
        std::istringstream w(line.substr(2));
        int a, b, c;
        w >> a >> b >> c;
        f << "3 " << a - 1 << " " << b - 1 << " " << c - 1 << "\n";
      }
  }
  auto mesh = read_closed_mesh(ply.string(), 1e-3);
  ASSERT_TRUE(mesh) << mesh.error().what();
  EXPECT_NEAR(mesh->enclosed_volume(), 2.4e-5, 1e-12);
}

TEST(Mesh, AnOpenMeshIsRefusedWithItsBoundaryEdgeCount) {
  const fs::path obj = scratch("open.obj");
  std::ofstream(obj) << box_obj(false, true);
  auto mesh = read_closed_mesh(obj.string(), 1e-3);
  ASSERT_FALSE(mesh);
  EXPECT_NE(mesh.error().what().find("not closed: 4 boundary edges"), std::string::npos) << mesh.error().what();
  EXPECT_NE(mesh.error().what().find("open.obj"), std::string::npos);
  auto missing = read_closed_mesh(scratch("nope.stl").string(), 1e-3);
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().what().find("no such file"), std::string::npos);
  const fs::path junk = scratch("junk.stl");
  std::ofstream(junk) << "solid x\nthis is not an stl\n";
  auto bad = read_closed_mesh(junk.string(), 1e-3);
  EXPECT_FALSE(bad);
}

// Voxelising the box at 1 mm gives its exact volume (its faces lie on voxel boundaries' midpoints
// only by chance, so allow one voxel layer: 2 % of the 24 mL); the real kidney's voxel volume is
// within 2 % of the mesh's enclosed volume (the SOURCE documents 191 mL), and its particles too.
TEST(Mesh, VoxelisedMeshesKeepTheirVolume) {
  const fs::path obj = scratch("box2.obj");
  std::ofstream(obj) << box_obj(false, false);
  auto box = read_closed_mesh(obj.string(), 1e-3);
  ASSERT_TRUE(box);
  const Volume vb = voxelize(*box, 1e-3);
  auto mb = select_label(vb, 1, "t", "x");
  ASSERT_TRUE(mb);
  EXPECT_NEAR(mb->volume_m3, 2.4e-5, 0.02 * 2.4e-5);

  auto kidney = read_closed_mesh(kKidney, 1e-3);
  ASSERT_TRUE(kidney) << kidney.error().what();
  EXPECT_EQ(kidney->triangles.size(), 6952u);
  const double enclosed = kidney->enclosed_volume();
  EXPECT_NEAR(enclosed, 191e-6, 1e-6) << "the documented 191 mL";
  for (double voxel : {2e-3, 1e-3}) {
    const Volume v = voxelize(*kidney, voxel);
    auto m = select_label(v, 1, "t", "x");
    ASSERT_TRUE(m);
    const MaskSample s = sample_mask(*m, 4e-3);
    double sampled = 0;
    for (double x : s.volumes) sampled += x;
    std::printf("  kidney voxelised at %.0f mm: %.2f mL (mesh %.2f mL), %zu particles at 4 mm, %.2f mL\n", voxel * 1e3, m->volume_m3 * 1e6,
                enclosed * 1e6, s.points.size(), sampled * 1e6);
    EXPECT_NEAR(m->volume_m3, enclosed, 0.02 * enclosed);
    EXPECT_NEAR(sampled, enclosed, 0.02 * enclosed);
  }
}

// A lattice anchor puts cell faces on its planes: the 2 x 3 x 4 cm box anchored at its corner is
// tiled by whole cells at any spacing that divides its edges (every particle at anchor + (k + 1/2)
// dx, every volume dx^3), so a region of n spacings from a face holds n layers. Centred on the mask
// instead, the cells straddle the faces: particles on them, with half a cell's volume.
TEST(Mesh, ALatticeAnchorPutsCellFacesOnItsPlanes) {
  const fs::path obj = scratch("box3.obj");
  std::ofstream(obj) << box_obj(false, false);
  auto box = read_closed_mesh(obj.string(), 1e-3);
  ASSERT_TRUE(box);
  for (double dx : {5e-3, 2.5e-3}) {
    const Volume v = voxelize(*box, dx / 4);
    auto mask = select_label(v, 1, "t", "x");
    ASSERT_TRUE(mask);
    const MaskSample anchored = sample_mask(*mask, dx, false, Vec3::Zero());
    const double cells = (0.02 / dx) * (0.03 / dx) * (0.04 / dx);
    EXPECT_EQ(static_cast<double>(anchored.points.size()), cells) << dx;
    double worst_offset = 0, worst_volume = 0;
    for (std::size_t k = 0; k < anchored.points.size(); ++k) {
      for (int a = 0; a < 3; ++a) {
        const double f = anchored.points[k][a] / dx - 0.5;
        worst_offset = std::max(worst_offset, std::abs(f - std::round(f)));
      }
      worst_volume = std::max(worst_volume, std::abs(anchored.volumes[k] / (dx * dx * dx) - 1));
    }
    EXPECT_LT(worst_offset, 1e-9) << dx;
    EXPECT_LT(worst_volume, 0.05) << dx << ": the cells are whole (up to the voxelisation)";
    const MaskSample centred = sample_mask(*mask, dx);
    double smallest = 1;
    for (double vol : centred.volumes) smallest = std::min(smallest, vol / (dx * dx * dx));
    std::printf("  box at %.1f mm: anchored %zu particles, worst volume error %.3f; centred %zu particles, smallest volume %.2f cells\n",
                dx * 1e3, anchored.points.size(), worst_volume, centred.points.size(), smallest);
    EXPECT_LT(smallest, 0.75) << "centred on the mask, the lattice straddles the faces";
  }
}

// Third-party decoders run in a child process (src/organ/isolate.cpp): a crash, an abort or a hang
// there is an error naming the file, and lapsph goes on; results and errors come back whole.
TEST(Isolate, ADecoderThatCrashesOrHangsIsAnErrorNamingTheFile) {
  auto value = run_isolated("a.stl", "assimp", 10, [] { return Decoded(std::string("bytes\0back", 10)); });
  ASSERT_TRUE(value) << value.error().what();
  EXPECT_EQ(*value, std::string("bytes\0back", 10));

  auto refused = run_isolated("a.stl", "assimp", 10, []() -> Decoded { return bad_input("a.stl", "header", "not a mesh"); });
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().kind, ErrorKind::kBadInput);
  EXPECT_EQ(refused.error().what(), "a.stl: header: not a mesh");

  auto aborted = run_isolated("b.stl", "assimp", 10, []() -> Decoded { std::abort(); });
  ASSERT_FALSE(aborted);
  EXPECT_EQ(aborted.error().kind, ErrorKind::kBadInput);
  EXPECT_NE(aborted.error().what().find("b.stl: could not be decoded: assimp crashed on it (signal 6, SIGABRT)"), std::string::npos)
      << aborted.error().what();

  auto hung = run_isolated("c.dcm", "GDCM", 0.3, []() -> Decoded { for (;;) ::pause(); });
  ASSERT_FALSE(hung);
  EXPECT_NE(hung.error().what().find("c.dcm: could not be decoded: GDCM did not finish within 0.3 s"), std::string::npos)
      << hung.error().what();
}

// With a memory limit, a decoder that sizes a buffer past it (as a lying header makes it do) fails
// to allocate it, an error naming the file, instead of filling memory; within the limit it works.
// Not under AddressSanitizer, where the limit is not set (its shadow takes terabytes).
TEST(Isolate, ADecoderPastItsMemoryLimitIsAnErrorNamingTheFile) {
  if (kAddressSanitizer) GTEST_SKIP() << "AddressSanitizer: the child's address space is not limited";
  constexpr std::uint64_t kLimit = 256u << 20;
  auto greedy = run_isolated("d.ply", "assimp", 30, []() -> Decoded {
    std::vector<char> claimed(std::size_t{4} << 30);  // zero-filled, as a decoder sizes a buffer from a header
    return std::string(1, claimed.back());
  }, kLimit);
  ASSERT_FALSE(greedy);
  EXPECT_EQ(greedy.error().kind, ErrorKind::kBadInput);
  EXPECT_NE(greedy.error().what().find("d.ply: could not be decoded: assimp needed more than the 256 MB it may use"), std::string::npos)
      << greedy.error().what();
  auto fits = run_isolated("e.ply", "assimp", 30, []() -> Decoded {
    std::vector<char> buffer(std::size_t{64} << 20, 'x');
    return std::string(1, buffer.back());
  }, kLimit);
  ASSERT_TRUE(fits) << fits.error().what();
  EXPECT_EQ(*fits, "x");
  EXPECT_EQ(decode_memory_limit(250u << 20), (std::uint64_t{1} << 30) + 16 * (std::uint64_t{250} << 20));
}

// Inputs that made assimp abort (in its post-processing) and loop, found by tests/fuzz: refused by name.
TEST(Isolate, MeshesThatBreakAssimpAreRefused) {
  ::setenv("LAPSPH_DECODE_TIMEOUT", "2", 1);
  for (const char* found : {"found_assimp_abort", "found_assimp_hang"}) {
    const std::string in = LAPSPH_SOURCE_DIR "/tests/fuzz/corpus/mesh/" + std::string(found);
    std::ifstream f(in, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    ASSERT_GT(bytes.size(), 1u);
    const char* ext[] = {".stl", ".obj", ".ply", ".off"};
    const std::string path = (std::filesystem::temp_directory_path() / (std::string("lapsph_") + found + ext[static_cast<unsigned char>(bytes[0]) % 4])).string();
    std::ofstream(path, std::ios::binary) << bytes.substr(1);
    auto mesh = read_mesh(path, 1e-3);
    ASSERT_FALSE(mesh) << found;
    EXPECT_EQ(mesh.error().kind, ErrorKind::kBadInput) << mesh.error().what();
    EXPECT_EQ(mesh.error().file, path);
    std::printf("  %s: %s\n", found, mesh.error().what().c_str());
  }
  ::unsetenv("LAPSPH_DECODE_TIMEOUT");
}

// A PLY or OFF header that claims more vertices or faces than the file holds, or a PLY header with
// a line that is not the format's, is refused by the element's name (or the line) before assimp reads it: assimp reserved what the header claimed (a 250-byte PLY
// claiming 2e9 vertices took 5 s and 1.8 GB of its process before this check). A count the file
// does hold is read as before.
TEST(Mesh, PlyAndOffCountsTheFileCannotHoldAreRefusedByName) {
  const std::string ply_head = "ply\nformat ascii 1.0\nelement vertex ";
  const std::string ply_rest =
      "\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  struct Case { std::string name, text, field; };
  const Case cases[] = {
      {"vertices.ply", ply_head + "2000000000" + ply_rest, "element vertex"},
      {"faces.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                    "element face 1000000\nproperty list uchar int vertex_indices\nend_header\n" + std::string(36, '\0') + std::string(13, '\0'),
       "element face"},
      {"vertices.off", "OFF\n2000000000 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "vertex count"},
      {"faces.off", "OFF\n# a comment\n3 2000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "face count"},
      // a line that is no PLY header line (a fuzzed header that made assimp reserve 80 GB had one)
      {"garbled.ply", "ply\nformat ascii 1.0\nelement vertex 3\nprop2\n" + ply_rest.substr(1), "header"},
  };
  for (const Case& c : cases) {
    const fs::path path = scratch(c.name);
    std::ofstream(path, std::ios::binary) << c.text;
    auto mesh = read_mesh(path.string(), 1e-3);
    ASSERT_FALSE(mesh) << c.name;
    EXPECT_EQ(mesh.error().kind, ErrorKind::kBadInput) << mesh.error().what();
    EXPECT_EQ(mesh.error().path, c.field) << mesh.error().what();
    EXPECT_NE(mesh.error().message.find(c.field == "header" ? "line 4 of the PLY header, \"prop2\"" : "claims"), std::string::npos)
        << mesh.error().what();
  }
  // the same files with the counts they hold: a triangle each (read by assimp, then refused as open)
  for (const auto& [name, text] : {std::pair<std::string, std::string>{"true.ply", ply_head + "3" + ply_rest},
                                   {"true.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"}}) {
    const fs::path path = scratch(name);
    std::ofstream(path, std::ios::binary) << text;
    auto mesh = read_mesh(path.string(), 1e-3);
    ASSERT_TRUE(mesh) << name << ": " << mesh.error().what();
    EXPECT_EQ(mesh->triangles.size(), 1u) << name;
  }
}
