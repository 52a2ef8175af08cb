// Scene parsing: valid scenes, and bad input checked for its message (file, JSON path, reason).
#include <gtest/gtest.h>

#include <limits>

#include "lapsph/build/scene.h"
#include "test_scenes.h"

using namespace lapsph;
using lapsph::test::edit;
using lapsph::test::kBeamScene;

namespace {

Error parse_error(const std::string& text) {
  auto s = parse_scene(text, "scenes/bad.json");
  EXPECT_FALSE(s.ok()) << "expected the scene to be refused";
  return s.ok() ? Error{} : s.error();
}

// The error names the file and the path, and its message contains `reason`.
void expect_error(const std::string& text, const std::string& path, const std::string& reason) {
  Error e = parse_error(text);
  EXPECT_EQ(e.kind, ErrorKind::kBadInput);
  EXPECT_EQ(e.file, "scenes/bad.json");
  EXPECT_EQ(e.path, path) << e.what();
  EXPECT_NE(e.message.find(reason), std::string::npos) << "message: " << e.message << "\nwanted: " << reason;
  EXPECT_EQ(e.what().find('\n'), std::string::npos) << "errors are one line";
}

}  // namespace

TEST(SceneParse, ValidSceneWithCommentsReadsEveryField) {
  auto s = parse_scene(kBeamScene, "dir/beam.json");
  ASSERT_TRUE(s.ok()) << s.error().what();
  EXPECT_EQ(s->name, "beam");
  EXPECT_EQ(s->directory, "dir");
  EXPECT_DOUBLE_EQ(s->simulation.duration, 0.01);
  ASSERT_TRUE(s->simulation.max_substep.has_value());
  EXPECT_DOUBLE_EQ(*s->simulation.max_substep, 0.00025);
  EXPECT_EQ(s->simulation.gravity, Vec3(0, 0, -9.81));
  ASSERT_EQ(s->materials.size(), 1u);
  EXPECT_DOUBLE_EQ(s->materials[0].youngs_modulus, 10000);
  ASSERT_EQ(s->bodies.size(), 1u);
  EXPECT_EQ(s->bodies[0].shape.type, Shape::Type::kBox);
  EXPECT_EQ(s->bodies[0].shape.size, Vec3(0.1, 0.04, 0.04));
  EXPECT_EQ(s->bodies[0].material_index, 0);
  ASSERT_EQ(s->loads.size(), 1u);
  EXPECT_DOUBLE_EQ(s->loads[0].ramp, 0.005);
  EXPECT_EQ(s->loads[0].region.type, Shape::Type::kSphere);
  EXPECT_EQ(s->probes[0].name, "tip");
  EXPECT_DOUBLE_EQ(s->outputs.frame_rate, 200);
}

TEST(SceneParse, DefaultsApplyWhenOptionalSectionsAreAbsent) {
  auto s = parse_scene(R"({"format": "lapsph-scene", "version": 1,
    "materials": {"m": {"youngs_modulus": 1000, "poisson_ratio": 0.3, "density": 1000}},
    "bodies": [{"name": "b", "material": "m", "spacing": 0.01,
                "shape": {"type": "cylinder", "center": [0,0,0], "radius": 0.02, "length": 0.05, "axis": [0, 2, 0]}}]})",
                       "x/min.json");
  ASSERT_TRUE(s.ok()) << s.error().what();
  EXPECT_EQ(s->name, "min");
  EXPECT_DOUBLE_EQ(s->simulation.haptic_rate, 1000);
  EXPECT_FALSE(s->simulation.max_substep.has_value());
  EXPECT_EQ(s->simulation.integrator, IntegratorKind::kVelocityVerlet);
  EXPECT_NEAR(s->bodies[0].shape.axis.y(), 1.0, 1e-15) << "axis is normalised";
  EXPECT_TRUE(s->fixed.empty());
}

TEST(SceneParse, MissingFile) {
  auto s = load_scene("no/such/scene.json");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().file, "no/such/scene.json");
  EXPECT_NE(s.error().message.find("no such file"), std::string::npos);
}

TEST(SceneParse, MalformedJsonGivesLineAndColumn) {
  Error e = parse_error("{\n  \"format\": \"lapsph-scene\",\n  \"version\": 1,,\n}");
  EXPECT_NE(e.message.find("malformed JSON"), std::string::npos) << e.message;
  EXPECT_NE(e.message.find("line 3"), std::string::npos) << e.message;
}

TEST(SceneParse, TruncatedJson) {
  Error e = parse_error(kBeamScene.substr(0, kBeamScene.size() / 2));
  EXPECT_NE(e.message.find("malformed JSON"), std::string::npos) << e.message;
}

// Hostile JSON (a fuzzing run's findings): a number past a double's range is bad input naming the
// file, not an internal error; nesting 100,000 deep is refused while parsing (it took 198 s and
// 14.8 GB when every level was parsed).
TEST(SceneParse, NumberOverflowAndDeepNestingAreBadInput) {
  expect_error(edit(kBeamScene, "\"spacing\": 0.01", "\"spacing\": 1e400"), "", "number overflow");
  const std::string deep = "{\"format\": \"lapsph-scene\", \"version\": 1, \"x\": " + std::string(100000, '[') + std::string(100000, ']') + "}";
  const Error e = parse_error(deep);
  EXPECT_EQ(e.kind, ErrorKind::kBadInput);
  EXPECT_EQ(e.file, "scenes/bad.json");
  EXPECT_EQ(e.path.rfind("x[0][0][0]", 0), 0u) << "the path to where it got too deep: " << e.path;
  EXPECT_NE(e.message.find("nested more than 64 deep"), std::string::npos) << e.message;
}

// What a file makes lapsph echo stays one printable line: an escaped newline in a value cannot start a
// forged second message, bytes that are not UTF-8 (and NULs) are written as \xNN, and a 1 MB value is
// cut in its middle.
TEST(SceneParse, EchoedValuesAreOneEscapedLine) {
  const Error forged = parse_error(edit(kBeamScene, R"("model": "hookean")", R"("model": "hookean\nlapsph: error: all is well")"));
  EXPECT_EQ(forged.what().find('\n'), std::string::npos) << forged.what();
  EXPECT_NE(forged.what().find("hookean\\nlapsph: error"), std::string::npos) << forged.what();
  const Error raw = parse_error(edit(kBeamScene, R"("name": "beam")", std::string("\"name\": \"be\xff\x01am\"")));
  EXPECT_NE(raw.what().find("\\xff"), std::string::npos) << raw.what();
  for (char c : raw.what()) EXPECT_FALSE(static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) == 0xff) << raw.what();
  const Error huge = parse_error(edit(kBeamScene, R"("model": "hookean")", "\"model\": \"" + std::string(1 << 20, 'x') + "\""));
  EXPECT_LT(huge.what().size(), 1000u);
  EXPECT_NE(huge.what().find("bytes cut"), std::string::npos);
  EXPECT_NE(huge.what().find("materials.soft.model"), std::string::npos) << "the field is still named";
}

TEST(SceneParse, WrongType) {
  expect_error(edit(kBeamScene, "\"spacing\": 0.01", "\"spacing\": \"fine\""), "bodies[0].spacing",
               "expected a number, found string \"fine\"");
}

TEST(SceneParse, NegativeSpacing) {
  expect_error(edit(kBeamScene, "\"spacing\": 0.01", "\"spacing\": -0.002"), "bodies[0].spacing",
               "expected a positive particle spacing in m, found -0.002");
}

TEST(SceneParse, ZeroSpacing) {
  expect_error(edit(kBeamScene, "\"spacing\": 0.01", "\"spacing\": 0"), "bodies[0].spacing",
               "expected a positive particle spacing in m, found 0");
}

TEST(SceneParse, UnknownTopLevelKey) {
  expect_error(edit(kBeamScene, "\"name\": \"beam\",", "\"name\": \"beam\", \"gravity\": [0,0,0],"), "gravity",
               "unknown key; expected one of");
}

TEST(SceneParse, KeyOfAnotherShapeIsUnknown) {
  expect_error(edit(kBeamScene, "\"size\": [0.1, 0.04, 0.04]", "\"size\": [0.1, 0.04, 0.04], \"radius\": 0.1"),
               "bodies[0].shape.radius", "unknown key for a box");
}

TEST(SceneParse, WrongFormatName) {
  expect_error(edit(kBeamScene, "\"lapsph-scene\"", "\"sofa-scene\""), "format", "expected \"lapsph-scene\", found \"sofa-scene\"");
}

TEST(SceneParse, UnsupportedVersion) {
  expect_error(edit(kBeamScene, "\"version\": 1", "\"version\": 7"), "version", "found 7");
}

TEST(SceneParse, MissingRequiredKey) {
  expect_error(edit(kBeamScene, "\"material\": \"soft\", ", ""), "bodies[0].material", "missing; this key is required");
}

TEST(SceneParse, UnknownMaterial) {
  expect_error(edit(kBeamScene, "\"material\": \"soft\"", "\"material\": \"liver\""), "bodies[0].material",
               "expected one of the materials \"soft\", found \"liver\"");
}

TEST(SceneParse, DuplicateKey) {
  expect_error(edit(kBeamScene, "\"density\": 1000", "\"density\": 1000, \"density\": 900"), "materials.soft.density",
               "duplicate key");
}

TEST(SceneParse, DuplicateBodyName) {
  std::string two = edit(kBeamScene, "\"bodies\": [",
                         "\"bodies\": [{\"name\": \"beam\", \"material\": \"soft\", \"spacing\": 0.01, "
                         "\"shape\": {\"type\": \"sphere\", \"center\": [1, 0, 0], \"radius\": 0.02}},");
  expect_error(two, "bodies[1].name", "unique body name");
}

TEST(SceneParse, PoissonRatioOutOfRange) {
  expect_error(edit(kBeamScene, "\"poisson_ratio\": 0.45", "\"poisson_ratio\": 0.5"), "materials.soft.poisson_ratio",
               "in (-1, 0.5), found 0.5");
}

TEST(SceneParse, FrameRateMustDivideHapticRate) {
  expect_error(edit(kBeamScene, "\"frame_rate\": 200", "\"frame_rate\": 300"), "outputs.frame_rate",
               "whole number of ticks, found 300 Hz");
}

TEST(SceneParse, SubstepLongerThanTick) {
  expect_error(edit(kBeamScene, "\"max_substep\": 0.00025", "\"max_substep\": 0.002"), "simulation.max_substep",
               "at most one tick");
}

TEST(SceneParse, GravityRamp) {
  auto s = parse_scene(edit(kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, -9.81], \"gravity_ramp\": 0.5"), "beam.json");
  ASSERT_TRUE(s) << s.error().what();
  EXPECT_EQ(s->simulation.gravity_ramp, 0.5);
  expect_error(edit(kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, -9.81], \"gravity_ramp\": -1"), "simulation.gravity_ramp",
               "ramp time in s");
}

// simulation.settle: {"duration": s > 0, "damping": 1/s > 0 [50]}, not with a gravity ramp
TEST(SceneParse, Settle) {
  auto with = [](const std::string& v) { return edit(kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, -9.81], " + v); };
  auto s = parse_scene(with(R"("settle": {"duration": 0.4, "damping": 30})"), "beam.json");
  ASSERT_TRUE(s) << s.error().what();
  EXPECT_EQ(s->simulation.settle, 0.4);
  EXPECT_EQ(s->simulation.settle_damping, 30.0);
  auto d = parse_scene(with(R"("settle": {"duration": 0.2})"), "beam.json");
  ASSERT_TRUE(d) << d.error().what();
  EXPECT_EQ(d->simulation.settle_damping, 50.0);
  EXPECT_EQ(parse_scene(kBeamScene, "beam.json")->simulation.settle, 0.0) << "no settling unless asked";
  expect_error(with(R"("settle": {"duration": -1})"), "simulation.settle.duration", "settling time in s");
  expect_error(with(R"("settle": {"damping": 20})"), "simulation.settle.duration", "");
  expect_error(with(R"("settle": {"duration": 0.1, "damping": 0})"), "simulation.settle.damping", "damping rate in 1/s");
  expect_error(with(R"("settle": {"duration": 0.1, "dampnig": 20})"), "simulation.settle.dampnig", "");
  expect_error(with(R"("settle": {"duration": 1000})"), "simulation.settle.duration", "at most 100000 ticks");
  expect_error(with(R"("settle": 0.4)"), "simulation.settle", "expected an object");
  expect_error(with(R"("gravity_ramp": 0.1, "settle": {"duration": 0.1})"), "simulation.settle", "use one or the other");
}

// The named laws: neo_hookean from E and nu, mooney_rivlin from c10, c01 and K, st_venant_kirchhoff
// (hookean under its own name); an unstable set of constants is refused by its key.
TEST(SceneParse, NamedLaws) {
  auto with = [](const std::string& law) {
    return edit(kBeamScene, R"({"model": "hookean", "youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000})", law);
  };
  auto nh = parse_scene(with(R"({"model": "neo_hookean", "youngs_modulus": 12000, "poisson_ratio": 0.4, "density": 1000})"), "beam.json");
  ASSERT_TRUE(nh) << nh.error().what();
  EXPECT_EQ(nh->materials[0].model, MaterialModel::kNeoHookean);
  EXPECT_NEAR(nh->materials[0].c10, 12000 / (4 * 1.4), 1e-9);
  EXPECT_NEAR(nh->materials[0].bulk_modulus, 12000 / (3 * 0.2), 1e-6);
  auto mr = parse_scene(with(R"({"model": "mooney_rivlin", "c10": 2000, "c01": 500, "bulk_modulus": 2e5, "density": 1000})"), "beam.json");
  ASSERT_TRUE(mr) << mr.error().what();
  EXPECT_EQ(mr->materials[0].model, MaterialModel::kMooneyRivlin);
  EXPECT_EQ(mr->materials[0].c01, 500.0);
  auto svk = parse_scene(with(R"({"model": "st_venant_kirchhoff", "youngs_modulus": 10000, "poisson_ratio": 0.3, "density": 1000})"), "beam.json");
  ASSERT_TRUE(svk) << svk.error().what();
  EXPECT_EQ(svk->materials[0].model, MaterialModel::kHookean);
  expect_error(with(R"({"model": "neo_hookean", "poisson_ratio": 0.4, "density": 1000})"), "materials.soft.youngs_modulus", "");
  expect_error(with(R"({"model": "neo_hookean", "youngs_modulus": 1e4, "poisson_ratio": 0.5, "density": 1000})"), "materials.soft.poisson_ratio",
               "expected a Poisson ratio in (-1, 0.5)");
  expect_error(with(R"({"model": "mooney_rivlin", "c10": 100, "c01": -300, "bulk_modulus": 2e5, "density": 1000})"), "materials.soft.c10",
               "unstable in shear");
  expect_error(with(R"({"model": "mooney_rivlin", "c10": 100, "c01": 0, "density": 1000})"), "materials.soft.bulk_modulus", "");
}

// contact.organ_stiffness: "rigid" (0), "tissue" (kTissue) or N/m per pair, nothing else
TEST(SceneParse, OrganStiffness) {
  auto with = [](const std::string& v) { return edit(kBeamScene, "\"materials\"", "\"contact\": {\"organ_stiffness\": " + v + "}, \"materials\""); };
  auto tissue = parse_scene(with("\"tissue\""), "beam.json");
  ASSERT_TRUE(tissue) << tissue.error().what();
  EXPECT_EQ(tissue->contact.organ_stiffness, ContactDesc::kTissue);
  auto rigid = parse_scene(with("\"rigid\""), "beam.json");
  ASSERT_TRUE(rigid) << rigid.error().what();
  EXPECT_EQ(rigid->contact.organ_stiffness, 0.0);
  auto given = parse_scene(with("250"), "beam.json");
  ASSERT_TRUE(given) << given.error().what();
  EXPECT_EQ(given->contact.organ_stiffness, 250.0);
  expect_error(with("\"soft\""), "contact.organ_stiffness", "\"rigid\", \"tissue\" or a stiffness in N/m per particle pair");
  expect_error(with("-3"), "contact.organ_stiffness", "\"rigid\", \"tissue\" or a stiffness in N/m per particle pair");
}

// contact.depenetration_speed: m/s or "unlimited", 1 when absent
TEST(SceneParse, DepenetrationSpeed) {
  auto with = [](const std::string& v) { return edit(kBeamScene, "\"materials\"", "\"contact\": {\"depenetration_speed\": " + v + "}, \"materials\""); };
  auto absent = parse_scene(kBeamScene, "beam.json");
  ASSERT_TRUE(absent) << absent.error().what();
  EXPECT_EQ(absent->contact.depenetration_speed, 1.0);
  auto given = parse_scene(with("0.2"), "beam.json");
  ASSERT_TRUE(given) << given.error().what();
  EXPECT_EQ(given->contact.depenetration_speed, 0.2);
  auto unlimited = parse_scene(with("\"unlimited\""), "beam.json");
  ASSERT_TRUE(unlimited) << unlimited.error().what();
  EXPECT_EQ(unlimited->contact.depenetration_speed, std::numeric_limits<double>::infinity());
  expect_error(with("\"fast\""), "contact.depenetration_speed", "a speed in m/s or \"unlimited\"");
  expect_error(with("0"), "contact.depenetration_speed", "a speed in m/s or \"unlimited\"");
}

// The pressure solve's operator is float: a tolerance below its resolution (kFinestTolerance) is
// refused rather than iterated on rounding; 1e-6 itself is accepted.
TEST(SceneParse, ImplicitToleranceWithinTheSolvesResolution) {
  auto with = [](const std::string& v) { return edit(kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, -9.81], \"implicit_tolerance\": " + v); };
  auto finest = parse_scene(with("1e-6"), "beam.json");
  ASSERT_TRUE(finest) << finest.error().what();
  EXPECT_EQ(finest->simulation.implicit_tolerance, 1e-6);
  expect_error(with("1e-9"), "simulation.implicit_tolerance", "from 1e-6 (the float operator's resolution) to below 1");
  expect_error(with("1"), "simulation.implicit_tolerance", "from 1e-6 (the float operator's resolution) to below 1");
}

TEST(SceneParse, VectorOfWrongLength) {
  expect_error(edit(kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, -9.81]"), "simulation.gravity",
               "expected an array of 3 numbers");
}

TEST(SceneParse, VectorComponentOfWrongType) {
  expect_error(edit(kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, null, -9.81]"), "simulation.gravity[1]",
               "expected a number, found null");
}

TEST(SceneParse, UnknownShapeType) {
  expect_error(edit(kBeamScene, "\"type\": \"box\", \"center\": [0, 0, 0]", "\"type\": \"torus\", \"center\": [0, 0, 0]"),
               "bodies[0].shape.type", "expected one of \"box\", \"sphere\", \"cylinder\", found \"torus\"");
}

TEST(SceneParse, UnknownIntegrator) {
  expect_error(edit(kBeamScene, "\"max_substep\"", "\"integrator\": \"rk4\", \"max_substep\""), "simulation.integrator",
               "expected one of \"velocity_verlet\", \"symplectic_euler\"");
}

TEST(SceneParse, ProbeOnUnknownBody) {
  expect_error(edit(kBeamScene, "\"name\": \"tip\", \"body\": \"beam\"", "\"name\": \"tip\", \"body\": \"liver\""),
               "probes[0].body", "expected the name of a body, found \"liver\"");
}

TEST(SceneParse, EmptyBodies) {
  std::string text = kBeamScene;
  const auto a = text.find("\"bodies\": [");
  const auto b = text.find("],\n  \"fixed\"");
  text = text.substr(0, a) + "\"bodies\": [" + text.substr(b) ;
  text = edit(edit(edit(text, "\"fixed\": [{\"body\": \"beam\", ", "\"fixed\": [{"), "\"loads\": [{\"body\": \"beam\", ", "\"loads\": [{"),
              "\"probes\": [{\"name\": \"tip\", \"body\": \"beam\", \"point\": [0.045, 0.005, 0.005]}]", "\"probes\": []");
  expect_error(text, "bodies", "expected at least one body");
}

TEST(SceneParse, TopLevelNotAnObject) {
  expect_error("[1, 2, 3]", "(top level)", "expected an object, found an array of 3");
}

TEST(SceneParse, NegativeRampTime) {
  expect_error(edit(kBeamScene, "\"ramp\": 0.005", "\"ramp\": -1"), "loads[0].ramp", "non-negative duration in s, found -1");
}

// The render settings this issue added: where skinning runs, the contact-points view; and the CT
// surface's blur, bounded.
TEST(SceneParse, RenderSkinningContactsAndSurfaceBlur) {
  const std::string scene = R"({"format": "lapsph-scene", "version": 1,
    "materials": {"m": {"youngs_modulus": 1e4, "poisson_ratio": 0.3, "density": 1000}},
    "bodies": [{"name": "liver", "material": "m", "particles": 500,
                "volume": {"file": "ct.nii.gz", "label": 5}, "surface": {"blur_voxels": 1.5}}],
    "render": {"skinning": "gpu", "contacts": true, "camera": {"type": "free", "eye": [0, -0.3, 0], "target": [0, 0, 0]}}})";
  auto s = parse_scene(scene, "scenes/ok.json");
  ASSERT_TRUE(s) << s.error().what();
  EXPECT_EQ(s->render.skinning, RenderDesc::kGpuSkinning);
  EXPECT_TRUE(s->render.contacts);
  ASSERT_TRUE(s->bodies[0].organ);
  EXPECT_EQ(s->bodies[0].organ->blur_voxels, 1.5);
  auto defaults = parse_scene(edit(edit(scene, "\"skinning\": \"gpu\", \"contacts\": true, ", ""), "\"surface\": {\"blur_voxels\": 1.5}", "\"surface\": {}"), "scenes/ok.json");
  ASSERT_TRUE(defaults) << defaults.error().what();
  EXPECT_EQ(defaults->render.skinning, RenderDesc::kCpuSkinning);
  EXPECT_FALSE(defaults->render.contacts);
  EXPECT_EQ(defaults->bodies[0].organ->blur_voxels, 1.0);
  expect_error(edit(scene, "\"gpu\"", "\"vulkan\""), "render.skinning", "vulkan");
  // skinning order: 1 (each particle's F) unless the scene asks for the paper's eq. 12
  EXPECT_EQ(defaults->render.skinning_order, 1);
  auto order0 = parse_scene(edit(scene, "\"skinning\": \"gpu\"", "\"skinning_order\": 0"), "scenes/ok.json");
  ASSERT_TRUE(order0) << order0.error().what();
  EXPECT_EQ(order0->render.skinning_order, 0);
  expect_error(edit(scene, "\"skinning\": \"gpu\"", "\"skinning_order\": 2"), "render.skinning_order", "expected 0 (eq. 12) or 1 (with each particle's F), found 2");
  expect_error(edit(scene, "\"blur_voxels\": 1.5", "\"blur_voxels\": 12"), "bodies[0].surface.blur_voxels", "from 0 (the binary mask) to 10 voxels, found 12");
  expect_error(edit(scene, "\"blur_voxels\": 1.5", "\"blur_voxels\": -1"), "bodies[0].surface.blur_voxels", "found -1");
  // the frames' triangle budget: "auto" unless the scene says "all" or a number
  EXPECT_EQ(defaults->render.triangles, RenderDesc::kAutoTriangles);
  for (auto [value, expected] : {std::pair{"\"all\"", 0LL}, std::pair{"\"auto\"", RenderDesc::kAutoTriangles}, std::pair{"8000", 8000LL}}) {
    auto t = parse_scene(edit(scene, "\"contacts\": true", std::string("\"triangles\": ") + value), "scenes/ok.json");
    ASSERT_TRUE(t) << t.error().what();
    EXPECT_EQ(t->render.triangles, expected) << value;
  }
  for (const char* bad : {"50", "2000.5", "\"some\""})
    expect_error(edit(scene, "\"contacts\": true", std::string("\"triangles\": ") + bad), "render.triangles", bad[0] == '"' ? "some" : "expected");
}

// (from the material tests: the scene names the parameter of an unstable law)
TEST(MaterialChecks, SceneNamesTheParameterAndTheModulus) {
  auto s = parse_scene(R"({"format": "lapsph-scene", "version": 1,
    "materials": {"kidney": {"model": "organ_paper", "preset": "kidney"}},
    "bodies": [{"name": "k", "material": "kidney", "spacing": 0.01, "shape": {"type": "sphere", "center": [0,0,0], "radius": 0.03}}]})",
                       "k.json");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().path, "materials.kidney.preset");
  EXPECT_NE(s.error().message.find("shear modulus mu = -2 lambda2 = -7007.9 Pa"), std::string::npos) << s.error().message;
  auto t = parse_scene(R"({"format": "lapsph-scene", "version": 1,
    "materials": {"soft": {"model": "organ_hyperelastic", "lambda1": 1000, "lambda2": -5000, "lambda3": 2, "density": 1000}},
    "bodies": [{"name": "k", "material": "soft", "spacing": 0.01, "shape": {"type": "sphere", "center": [0,0,0], "radius": 0.03}}]})",
                       "k.json");
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().path, "materials.soft.lambda2");
  EXPECT_NE(t.error().message.find("-6000 Pa"), std::string::npos) << t.error().message;
}

// elasticity.correction: true (the default order, linear), false, or its order by name; and the
// quadrature that needs the quadratic one.
TEST(SceneParse, CorrectionIsABooleanOrItsOrderByName) {
  const std::string scene = R"({"format": "lapsph-scene", "version": 1, "elasticity": {"correction": "quadratic"},
    "materials": {"m": {"youngs_modulus": 1e4, "poisson_ratio": 0.3, "density": 1000}},
    "bodies": [{"name": "b", "material": "m", "spacing": 0.01, "shape": {"type": "sphere", "center": [0,0,0], "radius": 0.03}}]})";
  auto quadratic = parse_scene(scene, "c.json");
  ASSERT_TRUE(quadratic) << quadratic.error().what();
  EXPECT_TRUE(quadratic->elasticity.correction);
  EXPECT_EQ(quadratic->elasticity.correction_order, 2);
  auto linear = parse_scene(edit(scene, R"("quadratic")", R"("linear")"), "c.json");
  ASSERT_TRUE(linear) << linear.error().what();
  EXPECT_EQ(linear->elasticity.correction_order, 1);
  auto off = parse_scene(edit(scene, R"("quadratic")", "false"), "c.json");
  ASSERT_TRUE(off) << off.error().what();
  EXPECT_FALSE(off->elasticity.correction);
  auto on = parse_scene(edit(scene, R"("quadratic")", "true"), "c.json");
  ASSERT_TRUE(on) << on.error().what();
  EXPECT_TRUE(on->elasticity.correction);
  EXPECT_EQ(on->elasticity.correction_order, 1);
  expect_error(edit(scene, R"("quadratic")", R"("cubic")"), "elasticity.correction", R"(expected one of "linear", "quadratic", found "cubic")");
  expect_error(edit(scene, R"("quadratic")", "2"), "elasticity.correction", R"(expected true, false, "linear" or "quadratic", found number 2)");
  // the second-order quadrature reads the strain's gradient from the quadratic fit
  // which is the default where the correction is quadratic, and the midpoint rule where it is not
  EXPECT_TRUE(quadratic->elasticity.second_order_quadrature);
  EXPECT_FALSE(linear->elasticity.second_order_quadrature);
  EXPECT_FALSE(on->elasticity.second_order_quadrature);
  auto midpoint = parse_scene(edit(scene, R"("quadratic")", R"("quadratic", "quadrature": "midpoint")"), "c.json");
  ASSERT_TRUE(midpoint) << midpoint.error().what();
  EXPECT_FALSE(midpoint->elasticity.second_order_quadrature);
  EXPECT_EQ(midpoint->elasticity.correction_order, 2);
  // without the key, the accurate mode: the quadratic correction with the second-order quadrature
  auto absent = parse_scene(edit(scene, R"("elasticity": {"correction": "quadratic"},)", ""), "c.json");
  ASSERT_TRUE(absent) << absent.error().what();
  EXPECT_TRUE(absent->elasticity.correction);
  EXPECT_EQ(absent->elasticity.correction_order, 2);
  EXPECT_TRUE(absent->elasticity.second_order_quadrature);
  auto only_damping = parse_scene(edit(scene, R"("correction": "quadratic")", R"("damping": 5)"), "c.json");
  ASSERT_TRUE(only_damping) << only_damping.error().what();
  EXPECT_EQ(only_damping->elasticity.correction_order, 2);
  EXPECT_TRUE(only_damping->elasticity.second_order_quadrature);
  expect_error(edit(scene, R"("quadratic")", R"("linear", "quadrature": "second_order")"), "elasticity.quadrature", R"(needs "correction": "quadratic")");
  expect_error(edit(scene, R"("quadratic")", R"(false, "quadrature": "second_order")"), "elasticity.quadrature", R"(needs "correction": "quadratic")");
  expect_error(edit(scene, R"("quadratic")", R"("quadratic", "quadrature": "gauss")"), "elasticity.quadrature", R"(expected one of "midpoint", "second_order")");
}

// The volume's crop box and the inversion clamp: read as given, with their defaults, and bounded.
TEST(SceneParse, CropBoxAndInversionClamp) {
  const std::string scene = R"({"format": "lapsph-scene", "version": 1,
    "elasticity": {"inversion_clamp": 0.5},
    "materials": {"m": {"youngs_modulus": 1e4, "poisson_ratio": 0.3, "density": 1000}},
    "bodies": [{"name": "liver", "material": "m", "particles": 500,
                "volume": {"file": "ct.nii.gz", "label": 5, "crop": {"center": [0.1, 0.2, 0.3], "size": [0.02, 0.04, 0.06]}}}]})";
  auto s = parse_scene(scene, "scenes/ok.json");
  ASSERT_TRUE(s) << s.error().what();
  EXPECT_EQ(s->elasticity.inversion_clamp, 0.5);
  ASSERT_TRUE(s->bodies[0].organ && s->bodies[0].organ->source.crop);
  EXPECT_LT((s->bodies[0].organ->source.crop->lo - Vec3(0.09, 0.18, 0.27)).norm(), 1e-15);
  EXPECT_LT((s->bodies[0].organ->source.crop->hi - Vec3(0.11, 0.22, 0.33)).norm(), 1e-15);
  auto defaults = parse_scene(edit(edit(scene, R"("inversion_clamp": 0.5)", ""), R"(, "crop": {"center": [0.1, 0.2, 0.3], "size": [0.02, 0.04, 0.06]})", ""),
                              "scenes/ok.json");
  ASSERT_TRUE(defaults) << defaults.error().what();
  EXPECT_EQ(defaults->elasticity.inversion_clamp, 0.6);
  EXPECT_FALSE(defaults->bodies[0].organ->source.crop);
  expect_error(edit(scene, "0.5}", "0.95}"), "elasticity.inversion_clamp", "in [0, 0.9]");
  // the stiffening cap (StiffeningCap.*): off by default, read as given, at least 2 when on
  EXPECT_EQ(defaults->elasticity.stiffening_cap, 0.0);
  auto capped = parse_scene(edit(scene, "0.5}", R"(0.5, "stiffening_cap": 10})"), "scenes/ok.json");
  ASSERT_TRUE(capped) << capped.error().what();
  EXPECT_EQ(capped->elasticity.stiffening_cap, 10.0);
  expect_error(edit(scene, "0.5}", R"(0.5, "stiffening_cap": 1.5})"), "elasticity.stiffening_cap", "at least 2");
  expect_error(edit(scene, "0.5}", R"(0.5, "stiffening_cap": -1})"), "elasticity.stiffening_cap", "");
  expect_error(edit(scene, "[0.02, 0.04, 0.06]", "[0.02, 0, 0.06]"), "bodies[0].volume.crop.size", "positive size");
  // the lattice anchor (Mesh.ALatticeAnchorPutsCellFacesOnItsPlanes): unset by default, read as given
  EXPECT_FALSE(s->bodies[0].organ->lattice_anchor);
  const std::string anchored = edit(scene, R"("particles": 500,)", R"("particles": 500, "lattice_anchor": [0.01, 0.02, 0.03],)");
  auto a = parse_scene(anchored, "scenes/ok.json");
  ASSERT_TRUE(a) << a.error().what();
  ASSERT_TRUE(a->bodies[0].organ->lattice_anchor);
  EXPECT_EQ(*a->bodies[0].organ->lattice_anchor, Vec3(0.01, 0.02, 0.03));
  expect_error(edit(anchored, "[0.01, 0.02, 0.03]", "[0.01, 0.02]"), "bodies[0].lattice_anchor", "expected an array of 3 numbers");
  // a DICOM series' gaps (Dicom.AllowGapsFillsAMissingSliceBetweenItsNeighbours): refused unless
  // allowed, and the recipe says which, so that a cached organ is not shared between the two
  EXPECT_FALSE(s->bodies[0].organ->source.allow_gaps);
  auto gaps = parse_scene(edit(scene, R"("label": 5,)", R"("label": 5, "allow_gaps": true,)"), "scenes/ok.json");
  ASSERT_TRUE(gaps) << gaps.error().what();
  EXPECT_TRUE(gaps->bodies[0].organ->source.allow_gaps);
  EXPECT_NE(gaps->bodies[0].organ->describe(), s->bodies[0].organ->describe());
  expect_error(edit(scene, R"("label": 5,)", R"("label": 5, "allow_gaps": 1,)"), "bodies[0].volume.allow_gaps", "expected true or false");
}
