// Uniaxial tension and compression from the command line, as a biomechanics user checks a law: the
// shipped scene assets/scenes/uniaxial.json (a block on three symmetry rollers, pulled along x by a
// load on its far face) run by `lapsph run` for each named law, the engineering stress read from
// reactions.csv (the roller's reaction, and a force probe across the mid-section) and the stretch
// from the two probes in probes.csv, against the law's closed form.
#include <gtest/gtest.h>

#include <map>
#include <regex>
#include <nlohmann/json.hpp>

#include "cli_run.h"
#include "elastic_fixture.h"
#include "lapsph/app/scene_json.h"
#include "uniaxial.h"

using namespace lapsph;

namespace {

const std::string kScene = std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/uniaxial.json";
constexpr double kSection = 0.03 * 0.03;  // m^2, the block's 6 x 6 particles of 5 mm
constexpr double kGauge = 0.03;           // m between the probes

// The last row of a CSV file, by column name.
std::map<std::string, double> last_row(const fs::path& file) {
  std::ifstream in(file);
  std::string header, line, last;
  std::getline(in, header);
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  std::map<std::string, double> row;
  std::stringstream names(header), values(last);
  std::string name, value;
  while (std::getline(names, name, ',') && std::getline(values, value, ',')) row[name] = std::stod(value);
  return row;
}

}  // namespace

// Each named law at a target stretch of 0.9 and 1.1: the load is the closed form's force there; the
// block settles at some stretch a (probes), and the stress the reaction reports (roller force over
// the section) must be the closed form's P11(a) within 1 %, the issue's bar. The lateral stretch is
// checked too, at the far probe, 12.5 mm from the y and z rollers' particle layers (the x roller
// holds one particle layer, and the next one's share of the stress is unbalanced: the lateral
// stretch is 1 % low within a block width of it). The load is a
// traction: spread by volume over the face's particles it would meet a boundary layer whose second
// row pulls the other way, and the block would not be homogeneous (measured: the stretch varies by
// 2 % along it, and compression comes out 1.5 % soft).
TEST(Uniaxial, EachNamedLawFromTheCommandLineMatchesItsClosedForm) {
  const nlohmann::json base = [] {
    std::ifstream in(kScene);
    return nlohmann::json::parse(in, nullptr, true, /*ignore_comments=*/true);
  }();
  const std::vector<nlohmann::json> laws = {
      {{"model", "neo_hookean"}, {"youngs_modulus", 10000}, {"poisson_ratio", 0.45}, {"density", 1000}},
      {{"model", "mooney_rivlin"}, {"c10", 1500}, {"c01", 300}, {"bulk_modulus", 60000}, {"density", 1000}},
      {{"model", "st_venant_kirchhoff"}, {"youngs_modulus", 10000}, {"poisson_ratio", 0.3}, {"density", 1000}}};
  const fs::path dir = fresh_dir("uniaxial");
  for (const nlohmann::json& material : laws) {
    for (const double target : {0.9, 1.1}) {
      nlohmann::json scene = base;
      scene["materials"]["tissue"] = material;
      auto parsed = parse_scene(scene.dump(), "uniaxial.json");
      ASSERT_TRUE(parsed) << parsed.error().what();
      const MaterialLaw law = material_law(parsed->materials[0]);
      const double load = test::uniaxial(law, target).P11 * kSection;
      scene["loads"][0]["force"] = {load, 0, 0};
      const fs::path file = dir / "scene.json", out = dir / "out";
      std::ofstream(file) << scene.dump(2);
      const Result r = run_lapsph("run " + file.string() + " --threads 1 --out " + out.string());
      ASSERT_EQ(r.code, 0) << r.output;

      const auto probes = last_row(out / "probes.csv"), reactions = last_row(out / "reactions.csv");
      const double a = 1 + (probes.at("far_ux") - probes.at("near_ux")) / kGauge;
      const double lateral = 1 + probes.at("far_uy") / 0.0125;  // the y roller holds the layer at y = 2.5 mm
      const double stress = -reactions.at("fixed[0]_fx") / kSection;  // the x roller holds the pull
      const test::Uniaxial closed = test::uniaxial(law, a);
      std::printf("  %s, target stretch %.2f: settled at %.4f (lateral %.4f, closed form %.4f); reaction stress %.2f Pa, "
                  "closed form P11(a) %.2f Pa, error %+.3f %%\n",
                  material["model"].get<std::string>().c_str(), target, a, lateral, closed.lateral, stress, closed.P11,
                  100 * (stress / closed.P11 - 1));
      EXPECT_NEAR(stress, load / kSection, 1e-3 * std::abs(stress)) << "the roller's reaction is the load, once settled";
      // the force probe across the mid-section reads the same stress inside the specimen; one over
      // the whole block reads the sum of every pair's equal and opposite forces: zero, to rounding
      const double section = -reactions.at("far_half_fx") / kSection;
      EXPECT_NEAR(section, closed.P11, 0.01 * std::abs(closed.P11)) << "the mid-section's force probe";
      EXPECT_LT(Vec3(reactions.at("whole_fx"), reactions.at("whole_fy"), reactions.at("whole_fz")).norm(), 1e-12 * std::abs(load));
      EXPECT_NEAR(stress, closed.P11, 0.01 * std::abs(closed.P11)) << material.dump() << " at " << target;
      EXPECT_NEAR(lateral, closed.lateral, 0.01 * std::abs(closed.lateral - 1)) << material.dump() << " at " << target;
      EXPECT_GT(std::abs(a - 1), 0.05) << "it must really stretch";
    }
  }
  fs::remove_all(dir);
}

// The traction distribution's claim: its shares are the nodal forces of the homogeneous state. A
// block stretched uniformly (any law, large strain) feels elastic forces only near its surface; on
// the face the load selects, the load's shares at the matching stress cancel them to rounding,
// second particle layer included (its share is negative). Spread by volume, the unbalanced force
// is most of a share (measured 0.84).
TEST(Uniaxial, TractionSharesBalanceTheHomogeneousStateAtTheFace) {
  const std::string load = R"(, "loads": [{"region": {"type": "box", "center": [0.0275, 0, 0], "size": [0.004, 1, 1]},
                               "force": [1, 0, 0], "distribution": "DIST"}])";
  auto residual = [&](const std::string& distribution) {
    const std::string extra = std::regex_replace(load, std::regex("DIST"), distribution);
    test::Block b = test::make_block(12, 6, 6, 0.005, R"({"model": "neo_hookean", "youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000})",
                                     "{}", extra);
    const test::Uniaxial u = test::uniaxial(b.model.elastic.laws[0], 1.2);
    Scratch w = test::forces_at(b.model, test::affine(b.model, u.F));
    const LoadModel& l = b.model.loads[0];
    const double total = u.P11 * 0.03 * 0.03;
    for (std::size_t k = 0; k < l.particles.size(); ++k) w.force[l.particles[k]].x() += l.weight[k] * total;
    double worst = 0, scale = 0;
    for (int i = 0; i < b.model.particle_count(); ++i) {
      if (b.model.rest_position[i].x() < 0.01) continue;  // the far face, which nothing holds here
      worst = std::max(worst, w.force[i].norm());
    }
    for (double wk : l.weight) scale = std::max(scale, std::abs(wk) * total);
    return worst / scale;
  };
  const double traction = residual("traction"), volume = residual("volume");
  std::printf("  largest unbalanced force at the loaded end / largest share: traction %.1e, by volume %.2f\n", traction, volume);
  EXPECT_LT(traction, 1e-9);
  EXPECT_GT(volume, 0.2);
}

// A traction needs one face: a region that takes a whole body has no net normal.
TEST(Uniaxial, ATractionOnAWholeBodyIsRefusedByField) {
  const std::string text = R"({"format": "lapsph-scene", "version": 1, "simulation": {"gravity": [0, 0, 0]},
    "materials": {"m": {"youngs_modulus": 10000, "poisson_ratio": 0.3, "density": 1000}},
    "bodies": [{"name": "b", "material": "m", "spacing": 0.005, "shape": {"type": "box", "center": [0, 0, 0], "size": [0.03, 0.03, 0.03]}}],
    "loads": [{"region": {"type": "box", "center": [0, 0, 0], "size": [1, 1, 1]}, "force": [1, 0, 0], "distribution": "traction"}]})";
  auto scene = parse_scene(text, "t.json");
  ASSERT_TRUE(scene) << scene.error().what();
  auto built = build_scene(*scene);
  ASSERT_FALSE(built);
  EXPECT_EQ(built.error().path, "loads[0].region");
  EXPECT_NE(built.error().message.find("one face"), std::string::npos) << built.error().message;
  auto bad = parse_scene(std::regex_replace(text, std::regex("\"traction\""), "\"area\""), "t.json");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().path, "loads[0].distribution");
}

// A bar hanging from a clamp under its own weight, with the split integrator (so the probe adds
// the implicit pressure's force to the explicit one): once settled, a force probe over the bar's
// lower half reads the weight of that half, upwards, the tissue above holding it up through the
// cut. The whole bar's probe reads zero at any tick: every pair's forces, pressure included, are
// equal and opposite; the pressure's coefficients are floats (src/engine/volume_solve.cpp), so they
// cancel to float rounding, 1e-8 of the weight measured, and the bound is 1e-6. The settling's
// residual motion sets the probe's tolerance: the reaction at the clamp, the same kind of balance,
// is checked to the same 0.5 %.
TEST(Uniaxial, AForceProbeReadsTheWeightBelowItsCut) {
  const std::string text = R"({"format": "lapsph-scene", "version": 1, "name": "hanging",
    "simulation": {"duration": 0.6, "integrator": "split", "cfl": 0.9, "gravity_ramp": 0.1},
    "elasticity": {"damping": 60},
    "materials": {"m": {"model": "neo_hookean", "youngs_modulus": 20000, "poisson_ratio": 0.45, "density": 1000}},
    "bodies": [{"name": "bar", "material": "m", "spacing": 0.005, "shape": {"type": "box", "center": [0, 0, 0], "size": [0.02, 0.02, 0.06]}}],
    "fixed": [{"region": {"type": "box", "center": [0, 0, 0.028], "size": [1, 1, 0.004]}}],
    "force_probes": [
      {"name": "lower", "body": "bar", "region": {"type": "box", "center": [0, 0, -0.015], "size": [1, 1, 0.03]}},
      {"name": "whole", "body": "bar", "region": {"type": "box", "center": [0, 0, 0], "size": [1, 1, 1]}}],
    "outputs": {"particles_vtk": false, "surfaces_vtk": false}})";
  auto scene = parse_scene(text, "hanging.json");
  ASSERT_TRUE(scene) << scene.error().what();
  auto built = build_scene(*scene);
  ASSERT_TRUE(built) << built.error().what();
  const Model& m = built->model;
  ASSERT_EQ(m.force_probe_names.size(), 2u);
  double lower_mass = 0.0, total_mass = 0.0;
  for (std::int32_t k = m.force_probe_begin[0]; k < m.force_probe_begin[1]; ++k) lower_mass += m.mass[m.force_probe_particles[k]];
  for (double mass : m.mass) total_mass += mass;
  ASSERT_GT(lower_mass, 0.3 * total_mass);

  const fs::path dir = fresh_dir("force_probe"), file = dir / "hanging.json", out = dir / "out";
  std::ofstream(file) << text;
  const Result r = run_lapsph("run " + file.string() + " --threads 2 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  const auto row = last_row(out / "reactions.csv");
  const double g = 9.81;
  std::printf("  lower half: %.6f N against its weight %.6f N; clamp %.6f N against the bar's %.6f N; whole bar %.2e N\n",
              row.at("lower_fz"), lower_mass * g, row.at("fixed[0]_fz"), total_mass * g, row.at("whole_fz"));
  EXPECT_NEAR(row.at("lower_fz"), lower_mass * g, 5e-3 * lower_mass * g);
  EXPECT_NEAR(row.at("fixed[0]_fz"), total_mass * g, 5e-3 * total_mass * g) << "the clamp holds the whole bar";
  EXPECT_LT(std::hypot(row.at("lower_fx"), row.at("lower_fy")), 1e-3 * lower_mass * g);
  EXPECT_LT(std::abs(row.at("whole_fz")), 1e-6 * total_mass * g);

  // every row: the whole bar's internal force sums to zero while it swings into place
  std::ifstream in(out / "reactions.csv");
  std::string line;
  std::getline(in, line);
  int rows = 0;
  double worst = 0.0;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream cells(line);
    for (std::string c; std::getline(cells, c, ',');) v.push_back(std::stod(c));
    ASSERT_EQ(v.size(), 2u + 3u * 3u);  // time, tick, the clamp's and the two probes' forces
    worst = std::max(worst, Vec3(v[8], v[9], v[10]).norm());
    ++rows;
  }
  EXPECT_EQ(rows, 601);
  EXPECT_LT(worst, 1e-6 * total_mass * g);

  auto summary = nlohmann::json::parse(std::ifstream(out / "summary.json"));
  ASSERT_EQ(summary["force_probes"].size(), 2u);
  EXPECT_EQ(summary["force_probes"][0]["region"], "lower");
  EXPECT_EQ(summary["force_probes"][0]["particles"], m.force_probe_begin[1] - m.force_probe_begin[0]);
  EXPECT_NEAR(summary["force_probes"][0]["final_n"][2].get<double>(), row.at("lower_fz"), 1e-12);
  fs::remove_all(dir);
}

// Force probes are read like every region: a region that selects nothing, a duplicate name, and a
// scene without elasticity are refused by field.
TEST(Uniaxial, ForceProbesAreRefusedByField) {
  const std::string base = R"({"format": "lapsph-scene", "version": 1, "simulation": {"gravity": [0, 0, 0]}ELASTIC,
    "materials": {"m": {"youngs_modulus": 10000, "poisson_ratio": 0.3, "density": 1000}},
    "bodies": [{"name": "b", "material": "m", "spacing": 0.005, "shape": {"type": "box", "center": [0, 0, 0], "size": [0.03, 0.03, 0.03]}}],
    "force_probes": [PROBES]})";
  const std::string inside = R"({"name": "p", "region": {"type": "box", "center": [0, 0, 0], "size": [1, 1, 1]}})";
  const std::string outside = R"({"name": "q", "region": {"type": "box", "center": [1, 0, 0], "size": [0.01, 0.01, 0.01]}})";
  auto scene_text = [&](const std::string& probes, const std::string& elastic) {
    return std::regex_replace(std::regex_replace(base, std::regex("PROBES"), probes), std::regex("ELASTIC"), elastic);
  };
  auto ok = parse_scene(scene_text(inside, ""), "t.json");
  ASSERT_TRUE(ok) << ok.error().what();
  ASSERT_TRUE(build_scene(*ok));

  auto empty = parse_scene(scene_text(inside + ", " + outside, ""), "t.json");
  ASSERT_TRUE(empty);
  auto built = build_scene(*empty);
  ASSERT_FALSE(built);
  EXPECT_EQ(built.error().path, "force_probes[1].region");
  EXPECT_NE(built.error().message.find("selects no particles"), std::string::npos) << built.error().message;

  auto twice = parse_scene(scene_text(inside + ", " + inside, ""), "t.json");
  ASSERT_FALSE(twice);
  EXPECT_EQ(twice.error().path, "force_probes[1].name");

  auto rigid = parse_scene(scene_text(inside, R"(, "elasticity": {"enabled": false})"), "t.json");
  ASSERT_TRUE(rigid) << rigid.error().what();
  auto no_tissue = build_scene(*rigid);
  ASSERT_FALSE(no_tissue);
  EXPECT_EQ(no_tissue.error().path, "force_probes[0]");
}
