// The instructor's report (src/app/instructor_report.cpp) on two small runs of one task, a failing
// trainee's set beside a passing expert's: the page is well-formed HTML, every image it embeds
// decodes at the size it declares, and every number in its tables is score.json's, to the bit.
// Bad run folders are refused by file and field.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "lapsph/app/instructor_report.h"
#include "lapsph/app/session.h"
#include "lapsph/render/image.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

// A ball probe pressing a clamped pad through a trocar, seen by a 0-degree scope from the side.
// The task: touch the pad's centre with 0.2-0.8 N for 0.1 s, never above 1 N, within 0.4 s.
std::string touch_scene(double depth) {
  std::ostringstream s;
  s << R"({"format": "lapsph-scene", "version": 1, "name": "touch",
    "simulation": {"duration": 0.45, "gravity": [0, 0, 0]},
    "elasticity": {"damping": 10, "correction": "linear"},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 50000, "poisson_ratio": 0.45, "density": 1000}},
    "bodies": [{"name": "pad", "material": "tissue", "spacing": 0.0025,
                "shape": {"type": "box", "center": [0, 0, -0.006], "size": [0.03, 0.02, 0.012]}}],
    "fixed": [{"region": {"type": "box", "center": [0, 0, -0.011], "size": [1, 1, 0.0025]}}],
    "instruments": [{"name": "probe", "spacing": 0.001,
      "parts": [{"sphere": {"radius": 0.005, "center": [0, 0, 0.003]}}],
      "trocar": [0, 0, 0.1], "direction": [0, 0, -1], "up": [0, 1, 0],
      "keyframes": [{"time": 0.0, "insertion": 0.088}, {"time": 0.2, "insertion": )"
    << depth << R"(}]}],
    "outputs": {"particles_vtk": false, "surfaces_vtk": false},
    "render": {"width": 160, "height": 120,
               "camera": {"type": "laparoscope", "trocar": [0.06, 0, 0.07], "direction": [-0.06, 0, -0.07], "up": [0, 0, 1],
                          "keyframes": [{"time": 0, "insertion": 0.0}]}},
    "task": {"name": "touch the pad",
             "goals": [{"type": "touch", "name": "centre", "body": "pad", "point": [0, 0, 0], "radius": 0.005, "force": [0.2, 0.8], "hold": 0.1}],
             "limits": {"force": 1.0, "time": 0.4}}})";
  return s.str();
}

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string decode_base64(const std::string& text) {
  std::string out;
  std::uint32_t bits = 0;
  int count = 0;
  for (char c : text) {
    if (c == '=') break;
    const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    const char* at = std::strchr(digits, c);
    if (!at || c == 0) return "<bad base64>";
    bits = (bits << 6) | static_cast<std::uint32_t>(at - digits);
    if ((count += 6) >= 8) out += static_cast<char>((bits >> (count -= 8)) & 0xff);
  }
  return out;
}

// Checks that the page is well-formed: every element closed in order (the void elements aside),
// every attribute value quoted. Returns "" or what is wrong.
std::string html_problem(const std::string& html) {
  const std::set<std::string> void_elements = {"meta", "img", "br", "link", "input", "hr"};
  std::vector<std::string> open;
  std::size_t i = 0;
  if (html.rfind("<!DOCTYPE html>", 0) != 0) return "no doctype";
  i = html.find('>') + 1;
  while ((i = html.find('<', i)) != std::string::npos) {
    const std::size_t end = html.find('>', i);
    if (end == std::string::npos) return "a tag never closed at " + std::to_string(i);
    std::string tag = html.substr(i + 1, end - i - 1);
    i = end + 1;
    const bool closing = !tag.empty() && tag[0] == '/';
    if (closing) tag.erase(0, 1);
    const std::string name = tag.substr(0, tag.find_first_of(" \t\n"));
    if (name.empty() || !std::all_of(name.begin(), name.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)); }))
      return "a bad tag name <" + tag.substr(0, 40) + ">";
    for (std::size_t eq = tag.find('='); eq != std::string::npos; eq = tag.find('=', tag.find('"', eq + 2) + 1))
      if (eq + 1 >= tag.size() || tag[eq + 1] != '"') return "an unquoted attribute in <" + tag.substr(0, 40) + ">";
    if (closing) {
      if (open.empty() || open.back() != name) return "</" + name + "> closes <" + (open.empty() ? "nothing" : open.back()) + ">";
      open.pop_back();
    } else if (!void_elements.count(name)) {
      open.push_back(name);
    }
  }
  return open.empty() ? "" : "<" + open.back() + "> never closed";
}

// The data-value attributes of the row whose `attribute` is `key`, in order.
std::vector<std::string> row_values(const std::string& html, const std::string& attribute, const std::string& key) {
  std::vector<std::string> values;
  const std::size_t row = html.find(attribute + "=\"" + key + "\"");
  if (row == std::string::npos) return values;
  const std::size_t row_end = html.find("</tr>", row);
  for (std::size_t at = html.find("data-value=\"", row); at < row_end; at = html.find("data-value=\"", at + 1)) {
    const std::size_t from = at + 12;
    values.push_back(html.substr(from, html.find('"', from) - from));
  }
  return values;
}

class Report : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("lapsph-report-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // the sphere's bottom reaches the pad at insertion 0.092: 1.5 mm in passes, 5 mm in is too hard
    for (auto [name, depth] : {std::pair{"expert", 0.0935}, {"trainee", 0.097}}) {
      std::ofstream(dir_ / (std::string(name) + ".json")) << touch_scene(depth);
      SessionOptions o;
      o.scene = (dir_ / (std::string(name) + ".json")).string();
      o.out = (dir_ / name).string();
      o.threads = 2;
      std::ostringstream log, warn;
      auto r = run_session(o, log, warn);
      ASSERT_TRUE(r) << r.error().what();
    }
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path dir_;
};
fs::path Report::dir_;

TEST(Base64, RfcVectors) {
  EXPECT_EQ(base64(""), "");
  EXPECT_EQ(base64("f"), "Zg==");
  EXPECT_EQ(base64("fo"), "Zm8=");
  EXPECT_EQ(base64("foo"), "Zm9v");
  EXPECT_EQ(base64("foob"), "Zm9vYg==");
  EXPECT_EQ(base64("fooba"), "Zm9vYmE=");
  EXPECT_EQ(base64("foobar"), "Zm9vYmFy");
  EXPECT_EQ(decode_base64(base64(std::string("\0\xff\x10 binary", 10))), std::string("\0\xff\x10 binary", 10));
}

TEST_F(Report, ThePageParsesItsImagesDecodeAndItsNumbersAreScoreJson) {
  ReportOptions o;
  o.run = (dir_ / "trainee").string();
  o.compare = (dir_ / "expert").string();
  o.out = (dir_ / "report.html").string();
  auto files = write_report(o);
  ASSERT_TRUE(files) << files.error().what();
  const std::string html = read(files->html);
  EXPECT_EQ(html_problem(html), "");

  // every embedded image decodes, at the size the page gives it: the force plot, the tip path over
  // the scope view and the key frames at least
  int images = 0;
  for (std::size_t at = html.find("<img "); at != std::string::npos; at = html.find("<img ", at + 1)) {
    const std::size_t src = html.find("src=\"data:image/png;base64,", at) + 27;
    const std::string data = html.substr(src, html.find('"', src) - src);
    auto image = decode_png(decode_base64(data));
    ASSERT_TRUE(image) << "image " << images;
    const std::size_t w = html.find("width=\"", at) + 7, h = html.find("height=\"", at) + 8;
    EXPECT_EQ(image->width, std::stoi(html.substr(w))) << "image " << images;
    EXPECT_EQ(image->height, std::stoi(html.substr(h))) << "image " << images;
    ++images;
  }
  EXPECT_EQ(images, files->images);
  EXPECT_GE(images, 3);
  EXPECT_NE(html.find("Tissue force over time"), std::string::npos);
  EXPECT_NE(html.find("tip's path over the last frame of the scope view"), std::string::npos);

  // the result, and every metric beside the expert's, as score.json has them
  const auto trainee = nlohmann::json::parse(read(dir_ / "trainee" / "score.json"));
  const auto expert = nlohmann::json::parse(read(dir_ / "expert" / "score.json"));
  ASSERT_EQ(trainee["result"], "failed");
  ASSERT_EQ(trainee["reason"], "force");
  ASSERT_EQ(expert["result"], "passed");
  EXPECT_NE(html.find(R"(data-result="failed" data-reason="force")"), std::string::npos);
  int compared = 0;
  for (const auto& [key, value] : trainee["metrics"].items()) {
    const std::vector<std::string> cells = row_values(html, "data-metric", key);
    ASSERT_EQ(cells.size(), 2u) << key;
    for (std::size_t run = 0; run < 2; ++run) {
      const nlohmann::json& v = (run == 0 ? trainee : expert)["metrics"][key];
      if (v.is_null()) {
        EXPECT_EQ(cells[run], "null") << key;
      } else {
        EXPECT_EQ(std::stod(cells[run]), v.get<double>()) << key << " (run " << run << ")";  // to the bit
        ++compared;
      }
    }
  }
  EXPECT_GE(compared, 2 * 12) << "a dozen metrics apply to a touch task";
  EXPECT_GT(trainee["metrics"]["peak_force_n"].get<double>(), 1.0) << "the table compares different runs";
  // the goal's time where each run met it ("not met", without a value, where it did not)
  std::vector<double> met_at;
  for (const auto* j : {&trainee, &expert})
    if ((*j)["goals"][0]["met"].get<bool>()) met_at.push_back((*j)["goals"][0]["time"].get<double>());
  ASSERT_FALSE(met_at.empty());
  const std::vector<std::string> goal = row_values(html, "data-goal", "0");
  ASSERT_EQ(goal.size(), met_at.size());
  for (std::size_t k = 0; k < goal.size(); ++k) EXPECT_EQ(std::stod(goal[k]), met_at[k]);

  // the PNG holds the same figures under a text block
  auto png = read_png(files->png);
  ASSERT_TRUE(png) << png.error().what();
  EXPECT_EQ(png->width, 960);
  EXPECT_GT(png->height, 3 * 300);
}

TEST_F(Report, BadRunFoldersAreRefusedByFileAndField) {
  ReportOptions o;
  o.run = (dir_ / "nowhere").string();
  auto missing = write_report(o);
  ASSERT_FALSE(missing);
  EXPECT_NE(std::string(missing.error().what()).find("score.json"), std::string::npos) << missing.error().what();

  // a run of another task is not set beside this one
  fs::copy(dir_ / "expert", dir_ / "other", fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  std::string score = read(dir_ / "other" / "score.json");
  score.replace(score.find("\"touch the pad\""), 15, "\"a different task\"");
  std::ofstream(dir_ / "other" / "score.json") << score;
  o.run = (dir_ / "trainee").string();
  o.compare = (dir_ / "other").string();
  auto other = write_report(o);
  ASSERT_FALSE(other);
  EXPECT_NE(std::string(other.error().what()).find("--compare"), std::string::npos) << other.error().what();

  // a damaged task.csv is named with its line and column; one cut mid-row reports up to its last whole row
  o.compare.clear();
  o.run = (dir_ / "other").string();
  std::string series = read(dir_ / "expert" / "task.csv");
  std::string bad = series;
  bad[bad.find('\n', bad.find('\n') + 1) + 1] = 'x';  // the third line's tick
  std::ofstream(dir_ / "other" / "task.csv") << bad;
  std::ofstream(dir_ / "other" / "score.json") << read(dir_ / "expert" / "score.json");
  auto damaged = write_report(o);
  ASSERT_FALSE(damaged);
  EXPECT_NE(std::string(damaged.error().what()).find("task.csv"), std::string::npos) << damaged.error().what();
  EXPECT_NE(std::string(damaged.error().what()).find("line 3, tick"), std::string::npos) << damaged.error().what();
  std::ofstream(dir_ / "other" / "task.csv") << series.substr(0, series.size() - 7);
  auto cut = write_report(o);
  EXPECT_TRUE(cut) << cut.error().what();

  // not JSON, or not a score
  std::ofstream(dir_ / "other" / "score.json") << "{\"format\": \"lapsph-score\", \"scene\": 3";
  auto broken = write_report(o);
  ASSERT_FALSE(broken);
  EXPECT_NE(std::string(broken.error().what()).find("not valid JSON"), std::string::npos) << broken.error().what();
  std::ofstream(dir_ / "other" / "score.json") << R"({"format": "lapsph-scene"})";
  auto wrong = write_report(o);
  ASSERT_FALSE(wrong);
  EXPECT_NE(std::string(wrong.error().what()).find("format"), std::string::npos) << wrong.error().what();
}

}  // namespace
