// `lapsph tradeoff` end to end: cases run alone (--index, $SLURM_ARRAY_TASK_ID) and merged, the CSV
// they make, the errors against the references, and the Pareto plot. A part of the CI sweep: the
// cantilever with both integrators and the default scene's reference, explicit and split cases
// (labelled slow: about half a minute of simulation).
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "cli_run.h"

namespace {

using Table = std::vector<std::map<std::string, std::string>>;

Table read_csv(const fs::path& p) {
  std::istringstream in(slurp(p));
  std::string line;
  std::vector<std::string> header;
  Table rows;
  auto split = [](const std::string& l) {
    std::vector<std::string> f(1);
    for (char c : l) {
      if (c == ',') f.emplace_back();
      else f.back().push_back(c);
    }
    return f;
  };
  if (std::getline(in, line)) header = split(line);
  while (std::getline(in, line)) {
    const auto f = split(line);
    EXPECT_EQ(f.size(), header.size()) << line;
    std::map<std::string, std::string> row;
    for (std::size_t k = 0; k < std::min(f.size(), header.size()); ++k) row[header[k]] = f[k];
    rows.push_back(row);
  }
  return rows;
}

double num(const std::map<std::string, std::string>& row, const std::string& key) {
  const auto it = row.find(key);
  return it == row.end() || it->second.empty() ? std::nan("") : std::stod(it->second);
}

const std::map<std::string, std::string>& find(const Table& t, int index, const std::string& problem) {
  for (const auto& r : t)
    if (r.at("case") == std::to_string(index) && r.at("problem") == problem) return r;
  static const std::map<std::string, std::string> none;
  ADD_FAILURE() << "no row for case " << index << " " << problem;
  return none;
}

}  // namespace

TEST(Tradeoff, CasesRunAloneAndMergeIntoTheCsvAndThePlot) {
  const fs::path dir = fresh_dir("tradeoff");
  const std::string scene = std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/default.json";
  const std::string common = " --sweep ci --threads 2 --duration 0.2 --scene " + scene;
  Result list = run_lapsph("tradeoff --sweep ci --list");
  ASSERT_EQ(list.code, 0) << list.output;
  ASSERT_NE(list.output.find("0 cantilever across=4 velocity_verlet cfl=0.3"), std::string::npos) << list.output;
  ASSERT_NE(list.output.find("4 default across=0 velocity_verlet cfl=0.15 (reference)"), std::string::npos) << list.output;
  ASSERT_NE(list.output.find("7 cantilever across=4 velocity_verlet cfl=0.6 accurate"), std::string::npos) << list.output;
  // cases 0, 4 and 7 in one folder, 1 and 6 in another; case 6 through a job array's variable
  for (int k : {0, 4, 7, 1}) {
    Result r = run_lapsph("tradeoff --index " + std::to_string(k) + common + " --out " + (dir / (k == 1 ? "b" : "a")).string());
    ASSERT_EQ(r.code, 0) << r.output;
  }
  const std::string array_job = "SLURM_ARRAY_TASK_ID=6 " + std::string(LAPSPH_EXE) + " tradeoff" + common + " --out " + (dir / "b").string();
  Result arr = lapsph_command(array_job);
  ASSERT_EQ(arr.code, 0) << arr.output;
  EXPECT_TRUE(fs::exists(dir / "b" / "case_0006.csv")) << "$SLURM_ARRAY_TASK_ID picks the case";
  EXPECT_FALSE(fs::exists(dir / "b" / "case_0002.csv")) << "and only that case";

  Result merged = run_lapsph("tradeoff --merge " + (dir / "a").string() + " " + (dir / "b").string() + " --out " + (dir / "m").string());
  ASSERT_EQ(merged.code, 0) << merged.output;
  const Table t = read_csv(dir / "m" / "tradeoff.csv");
  ASSERT_EQ(t.size(), 7u) << "three beam rows, and the probes and grasper rows of cases 4 and 6";
  for (const auto& r : t) {
    EXPECT_GT(num(r, "cost"), 0.0) << "wall seconds per simulated second";
    EXPECT_GT(num(r, "particles"), 0.0);
  }

  // the cantilever against P L^3 / (3 E I), recomputed here: 1 cm square, L = 0.1 m, E = 1 MPa
  const double exact = 0.0025 * std::pow(0.1, 3) / (3 * 1e6 * std::pow(0.01, 4) / 12);
  for (int k : {0, 1}) {
    const auto& r = find(t, k, "cantilever");
    EXPECT_NEAR(num(r, "expected"), exact, 1e-12 * exact);
    EXPECT_NEAR(num(r, "error"), std::abs(num(r, "value") / exact - 1), 1e-6);
    // at 4 across the beam is about 38 % too soft (tests/test_cantilever.cpp): the error is the
    // discretisation's, and the split integrator reaches the same statics (the 2 % bar)
    EXPECT_GT(num(r, "error"), 0.2);
    EXPECT_LT(num(r, "error"), 0.6);
  }
  // the accurate mode (the quadratic correction with the second-order quadrature) at the same 4
  // across: 2.4 % measured (tests/test_cantilever.cpp), asserted below 3.5 %, and compared with the
  // explicit integrator in its own mode
  const auto& accurate = find(t, 7, "cantilever");
  EXPECT_EQ(accurate.at("mode"), "accurate");
  EXPECT_EQ(find(t, 0, "cantilever").at("mode"), "linear");
  EXPECT_NEAR(num(accurate, "error"), std::abs(num(accurate, "value") / exact - 1), 1e-6);
  EXPECT_LT(num(accurate, "error"), 0.035);
  EXPECT_EQ(num(accurate, "vs_explicit"), 0.0) << "against velocity Verlet in the accurate mode, itself";
  EXPECT_EQ(find(t, 0, "cantilever").at("integrator"), "velocity_verlet");
  EXPECT_EQ(find(t, 1, "cantilever").at("integrator"), "split");
  EXPECT_EQ(num(find(t, 0, "cantilever"), "vs_explicit"), 0.0);
  EXPECT_LT(num(find(t, 1, "cantilever"), "vs_explicit"), 0.02);
  EXPECT_LT(num(find(t, 1, "cantilever"), "substeps_per_tick"), 0.5 * num(find(t, 0, "cantilever"), "substeps_per_tick"));

  // the default scene's probes against the reference case 4, from the probes files of two folders
  EXPECT_EQ(num(find(t, 4, "default_probes"), "error"), 0.0) << "the reference against itself";
  const double split_error = num(find(t, 6, "default_probes"), "error");
  EXPECT_GT(split_error, 0.0);
  EXPECT_LT(split_error, 0.2);
  EXPECT_EQ(num(find(t, 6, "default_probes"), "expected"), num(find(t, 4, "default_probes"), "value"));

  // all in one folder merges to the same rows, and the same errors: the errors do not depend on
  // how the sweep was spread
  for (const char* f : {"case_0001.csv", "case_0006.csv", "case_0006_probes.csv"}) fs::copy_file(dir / "b" / f, dir / "a" / f);
  Result one = run_lapsph("tradeoff --merge " + (dir / "a").string() + " --out " + (dir / "one").string());
  ASSERT_EQ(one.code, 0) << one.output;
  const Table u = read_csv(dir / "one" / "tradeoff.csv");
  ASSERT_EQ(u.size(), t.size());
  for (std::size_t k = 0; k < t.size(); ++k) EXPECT_EQ(u[k].at("error"), t[k].at("error")) << k;

  // the Pareto plot: one panel per measured problem
  const std::string png = slurp(dir / "m" / "tradeoff.png");
  ASSERT_GT(png.size(), 24u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  auto be32 = [&](std::size_t at) {  // IHDR: width and height, big-endian, at bytes 16 and 20
    return (static_cast<unsigned char>(png[at]) << 24) | (static_cast<unsigned char>(png[at + 1]) << 16) |
           (static_cast<unsigned char>(png[at + 2]) << 8) | static_cast<unsigned char>(png[at + 3]);
  };
  EXPECT_EQ(be32(16), 640);
  EXPECT_GE(be32(20), 2 * 420) << "the cantilever's and the probes' panels at least";

  // a case file that is not one, and a case past the sweep, are refused by name
  std::ofstream(dir / "a" / "case_0009.csv") << "time,tick\n1,2\n";
  Result bad = run_lapsph("tradeoff --merge " + (dir / "a").string() + " --out " + (dir / "bad").string());
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("case_0009.csv"), std::string::npos) << bad.output;
  Result past = run_lapsph("tradeoff --sweep ci --index 99 --out " + (dir / "bad").string());
  EXPECT_EQ(past.code, 2);
  EXPECT_NE(past.output.find("--index"), std::string::npos) << past.output;
  fs::remove_all(dir);
}
