// Outputs read back: the VTK series (structure that ParaView needs), probes.csv, summary.json.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "lapsph/app/output.h"
#include "lapsph/organ/prepare.h"
#include "test_scenes.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path fresh_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("lapsph-test-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

// The whitespace-separated values of the DataArray called `name` (plain string search: std::regex
// recurses per character and overflows the stack on arrays this long).
std::vector<std::string> data_array(const std::string& xml, const std::string& name, std::string* attributes = nullptr) {
  const std::size_t at = xml.find("Name=\"" + name + "\"");
  if (at == std::string::npos) return {};
  const std::size_t open = xml.rfind("<DataArray", at), close = xml.find('>', at), end = xml.find("</DataArray>", at);
  if (open == std::string::npos || close == std::string::npos || end == std::string::npos) return {};
  if (attributes) *attributes = xml.substr(open, close - open);
  std::istringstream in(xml.substr(close + 1, end - close - 1));
  std::vector<std::string> v;
  for (std::string t; in >> t;) v.push_back(t);
  return v;
}

struct Built {
  SceneDesc scene;
  BuiltScene built;
};

Built beam() {
  auto scene = parse_scene(lapsph::test::kBeamScene, "t.json");
  auto built = build_scene(*scene);
  return {*scene, *built};
}

}  // namespace

TEST(VtkOutput, VtuHasPointsCellsAndPointDataThatReadBack) {
  Built b = beam();
  State s = initial_state(b.built.model);
  s.position[7] += Vec3(0.001, -0.002, 0.125);
  const fs::path dir = fresh_dir("vtu");
  fs::create_directories(dir);
  ASSERT_TRUE(write_vtu((dir / "f.vtu").string(), b.built.model, s).ok());
  const std::string xml = slurp(dir / "f.vtu");
  const std::size_t n = 160;
  EXPECT_NE(xml.find("<VTKFile type=\"UnstructuredGrid\""), std::string::npos);
  EXPECT_NE(xml.find("NumberOfPoints=\"160\" NumberOfCells=\"160\""), std::string::npos);
  std::string attrs;
  auto pos = data_array(xml, "position", &attrs);
  EXPECT_NE(attrs.find("NumberOfComponents=\"3\""), std::string::npos);
  ASSERT_EQ(pos.size(), 3 * n);
  EXPECT_EQ(std::stod(pos[3 * 7 + 2]), s.position[7].z()) << "numbers round-trip exactly";
  auto disp = data_array(xml, "displacement");
  ASSERT_EQ(disp.size(), 3 * n);
  EXPECT_EQ(std::stod(disp[3 * 7 + 1]), s.position[7].y() - b.built.model.rest_position[7].y());
  EXPECT_EQ(data_array(xml, "velocity").size(), 3 * n);
  EXPECT_EQ(data_array(xml, "body").size(), n);
  auto clamped = data_array(xml, "clamped");
  ASSERT_EQ(clamped.size(), n);
  EXPECT_EQ(std::count(clamped.begin(), clamped.end(), "1"), 16);
  auto conn = data_array(xml, "connectivity"), off = data_array(xml, "offsets"), types = data_array(xml, "types");
  ASSERT_EQ(conn.size(), n);
  ASSERT_EQ(off.size(), n);
  EXPECT_EQ(off.back(), "160");
  EXPECT_EQ(std::count(types.begin(), types.end(), "1"), static_cast<long>(n)) << "VTK_VERTEX cells";
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_FALSE(e.path().string().ends_with(".partial")) << "a temporary was left: " << e.path();
  fs::remove_all(dir);
}

TEST(VtkOutput, SeriesCollectionListsEveryFrameWithItsTime) {
  Built b = beam();
  const fs::path dir = fresh_dir("pvd");
  fs::create_directories(dir);
  VtkSeriesWriter w(dir.string(), "particles");
  State s = initial_state(b.built.model);
  for (int f = 0; f < 3; ++f) {
    s.tick = 5 * f;
    ASSERT_TRUE(w.on_frame(b.built, s, {}).ok());
  }
  ASSERT_TRUE(w.finish().ok());
  const std::string pvd = slurp(dir / "particles.pvd");
  EXPECT_NE(pvd.find("type=\"Collection\""), std::string::npos);
  std::regex re("timestep=\"([^\"]+)\"[^>]*file=\"([^\"]+)\"");
  std::vector<double> times;
  for (auto it = std::sregex_iterator(pvd.begin(), pvd.end(), re); it != std::sregex_iterator(); ++it) {
    times.push_back(std::stod((*it)[1]));
    EXPECT_TRUE(fs::exists(dir / (*it)[2].str())) << (*it)[2];
  }
  EXPECT_EQ(times, (std::vector<double>{0.0, 0.005, 0.01}));
  fs::remove_all(dir);
}

TEST(ProbeOutput, OneRowPerTickWithDisplacement) {
  Built b = beam();
  const fs::path dir = fresh_dir("csv");
  fs::create_directories(dir);
  {
    auto w = ProbeCsvWriter::open(b.built, (dir / "probes.csv").string());
    ASSERT_TRUE(w.ok());
    State s = initial_state(b.built.model);
    ASSERT_TRUE((*w)->on_frame(b.built, s, {}).ok());
    s.tick = 1;
    for (Vec3& x : s.position) x.z() -= 0.003;  // the probe interpolates: a translation reads exactly
    ASSERT_TRUE((*w)->on_tick(b.built, s, {}).ok());
    ASSERT_TRUE((*w)->on_frame(b.built, s, {}).ok()) << "a frame on the same tick writes no second row";
  }
  std::istringstream in(slurp(dir / "probes.csv"));
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0], "time,tick,tip_ux,tip_uy,tip_uz");
  EXPECT_EQ(lines[1], "0,0,0,0,0");
  EXPECT_EQ(lines[2].substr(0, 10), "0.001,1,0,");
  EXPECT_NEAR(std::stod(lines[2].substr(lines[2].rfind(',') + 1)), -0.003, 1e-15);
  fs::remove_all(dir);
}

TEST(Summary, WrittenAtomicallyAsValidJson) {
  Built b = beam();
  const fs::path dir = fresh_dir("summary");
  fs::create_directories(dir);
  RunReport r;
  r.completed = false;
  r.failure = "tick 3: particle 9 has a non-finite \"position\"";
  r.ticks = 3;
  r.final_hash = 0xabcdef0123456789ull;
  SummaryInfo info;
  info.version = "9.9";
  info.threads = 2;
  info.outputs = {"probes.csv"};
  ASSERT_TRUE(write_summary((dir / "summary.json").string(), b.built, r, info).ok());
  auto j = nlohmann::json::parse(slurp(dir / "summary.json"));
  EXPECT_EQ(j["status"], "failed");
  EXPECT_EQ(j["failure"], r.failure) << "quotes are escaped";
  EXPECT_EQ(j["final_state_hash"], "abcdef0123456789");
  EXPECT_EQ(j["particles"], 160);
  EXPECT_EQ(j["threads"], 2);
  EXPECT_EQ(j["stages"].size(), b.built.config.stages.size());
  EXPECT_TRUE(j["timings"].contains("integrate"));
  EXPECT_TRUE(j["pacing"].contains("deadlines_missed"));
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_FALSE(e.path().string().ends_with(".partial")) << "a temporary was left: " << e.path();
  fs::remove_all(dir);
}

TEST(OutputDir, PreviousRunLooksUnfinishedUntilTheNewSummary) {
  const fs::path dir = fresh_dir("prepare");
  fs::create_directories(dir);
  for (const char* f : {"summary.json", "probes.csv", "particles.pvd", "particles_000003.vtu", "notes.txt"})
    std::ofstream(dir / f) << "old";
  ASSERT_TRUE(prepare_output_dir(dir.string()).ok());
  EXPECT_FALSE(fs::exists(dir / "summary.json"));
  EXPECT_FALSE(fs::exists(dir / "particles_000003.vtu"));
  EXPECT_TRUE(fs::exists(dir / "notes.txt")) << "files that are not ours are left alone";
  fs::remove_all(dir);
}

TEST(OutputDir, UnwritableFolderIsBadInput) {
  const fs::path dir = fresh_dir("blocked");
  fs::create_directories(dir);
  std::ofstream(dir / "file") << "x";
  auto st = prepare_output_dir((dir / "file" / "sub").string());
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().kind, ErrorKind::kBadInput);
  EXPECT_EQ(st.error().path, "--out");
  fs::remove_all(dir);
}

// A full disk is said to be one: /dev/full fails every write with ENOSPC, as a full file system
// does. Every output (summary, VTK, PNG frames, model files) writes through write_file_atomically
// and this loop, which on a failure leaves no partial file behind.
TEST(OutputFiles, AFullDiskIsReportedAsOne) {
  const int fd = ::open("/dev/full", O_WRONLY | O_CLOEXEC);
  if (fd < 0) GTEST_SKIP() << "no /dev/full here";
  const Status st = write_all("out/frame_000001.png", fd, std::string(4096, 'x'));
  ::close(fd);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().file, "out/frame_000001.png");
  EXPECT_NE(st.error().message.find("the disk is full (4096 of 4096 bytes left to write)"), std::string::npos) << st.error().what();
  const fs::path dir = fresh_dir("atomic");
  fs::create_directories(dir);
  ASSERT_TRUE(write_file_atomically((dir / "a.txt").string(), "whole").ok());
  std::ifstream in(dir / "a.txt");
  std::string text;
  in >> text;
  EXPECT_EQ(text, "whole");
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 1u) << "no temporary left beside it";
  const Status missing = write_file_atomically((dir / "no" / "b.txt").string(), "x");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("No such file or directory"), std::string::npos) << missing.error().what();
  fs::remove_all(dir);
}
