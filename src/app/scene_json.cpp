// Scene files: JSON with comments, strict. nlohmann::json is used here and nowhere else.
//
// Every value is read through Obj, which records the keys it was asked for; a key in the file that
// nobody asked for is an error that lists the keys that are allowed there. Errors carry the file, the
// JSON path ("bodies[1].shape.radius") and what was expected versus what was found.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "lapsph/engine/elastic.h"
#include "lapsph/engine/materials.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/app/instructor_report.h"

namespace lapsph {
namespace {

using json = nlohmann::json;

// Thrown inside this file only; parse_scene turns it back into an Error value.
struct SceneFailure {
  Error error;
};

[[noreturn]] void fail(const std::string& file, const std::string& path, const std::string& msg) {
  throw SceneFailure{bad_input(file, path, msg)};
}

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

std::string index_path(const std::string& path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

// "string \"abc\"", "number -2", "object", ...
std::string found(const json& j) {
  std::string text;
  if (j.is_object()) return "an object";
  if (j.is_array()) return "an array of " + std::to_string(j.size());
  text = j.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return std::string(j.type_name()) + " " + text;
}

std::string fmt(double v) { return format_number(v); }

class Obj {
 public:
  Obj(const std::string& file, const json& j, std::string path, std::string what = "")
      : file_(file), j_(j), path_(std::move(path)), what_(std::move(what)) {
    if (!j_.is_object()) fail(file_, path_.empty() ? "(top level)" : path_, "expected an object, found " + found(j_));
  }

  const std::string& path() const { return path_; }
  void describe_as(std::string what) { what_ = std::move(what); }
  const std::string& file() const { return file_; }
  std::string at(const std::string& key) const { return join(path_, key); }

  bool has(const std::string& key) const { return j_.contains(key); }

  const json* get(const std::string& key) {
    known_.push_back(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }

  const json& require(const std::string& key) {
    const json* v = get(key);
    if (!v) fail(file_, at(key), "missing; this key is required");
    return *v;
  }

  double number(const std::string& key, std::optional<double> fallback = std::nullopt) {
    const json* v = fallback ? get(key) : &require(key);
    if (!v) return *fallback;
    if (!v->is_number()) fail(file_, at(key), "expected a number, found " + found(*v));
    return v->get<double>();
  }

  // A number > 0 (and finite); `unit` goes into the message.
  double positive(const std::string& key, const std::string& unit, std::optional<double> fallback = std::nullopt) {
    double x = number(key, fallback);
    if (!(x > 0.0) || !std::isfinite(x))
      fail(file_, at(key), "expected a positive " + unit + ", found " + fmt(x));
    return x;
  }

  double non_negative(const std::string& key, const std::string& unit, double fallback) {
    double x = number(key, fallback);
    if (!(x >= 0.0) || !std::isfinite(x))
      fail(file_, at(key), "expected a non-negative " + unit + ", found " + fmt(x));
    return x;
  }

  std::string string(const std::string& key, std::optional<std::string> fallback = std::nullopt) {
    const json* v = fallback ? get(key) : &require(key);
    if (!v) return *fallback;
    if (!v->is_string()) fail(file_, at(key), "expected a string, found " + found(*v));
    return v->get<std::string>();
  }

  bool boolean(const std::string& key, bool fallback) {
    const json* v = get(key);
    if (!v) return fallback;
    if (!v->is_boolean()) fail(file_, at(key), "expected true or false, found " + found(*v));
    return v->get<bool>();
  }

  Vec3 vec3(const std::string& key, std::optional<Vec3> fallback = std::nullopt) {
    const json* v = fallback ? get(key) : &require(key);
    if (!v) return *fallback;
    if (!v->is_array() || v->size() != 3)
      fail(file_, at(key), "expected an array of 3 numbers [x, y, z], found " + found(*v));
    Vec3 r;
    for (int i = 0; i < 3; ++i) {
      if (!(*v)[i].is_number()) fail(file_, index_path(at(key), i), "expected a number, found " + found((*v)[i]));
      r[i] = (*v)[i].get<double>();
    }
    return r;
  }

  // One of `choices`; returns its index.
  int choice(const std::string& key, const std::vector<std::string>& choices, std::optional<int> fallback = std::nullopt) {
    std::string s = string(key, fallback ? std::optional<std::string>(choices[*fallback]) : std::nullopt);
    for (std::size_t i = 0; i < choices.size(); ++i)
      if (s == choices[i]) return static_cast<int>(i);
    fail(file_, at(key), "expected one of " + list(choices) + ", found \"" + s + "\"");
  }

  // Every key present must have been asked for.
  void done() const {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (std::find(known_.begin(), known_.end(), it.key()) == known_.end())
        fail(file_, at(it.key()), "unknown key" + (what_.empty() ? "" : " for " + what_) + "; expected one of " + list(known_));
    }
  }

  static std::string list(const std::vector<std::string>& names) {
    std::string s;
    for (std::size_t i = 0; i < names.size(); ++i) s += (i ? ", " : "") + ("\"" + names[i] + "\"");
    return s;
  }

 private:
  const std::string& file_;
  const json& j_;
  std::string path_;
  std::string what_;
  std::vector<std::string> known_;
};

const json& array_at(Obj& o, const std::string& key, bool required) {
  static const json kEmpty = json::array();
  const json* v = required ? &o.require(key) : o.get(key);
  if (!v) return kEmpty;
  if (!v->is_array()) fail(o.file(), o.at(key), "expected an array, found " + found(*v));
  return *v;
}

Shape read_shape(const std::string& file, const json& j, const std::string& path) {
  Obj o(file, j, path);
  Shape s;
  int type = o.choice("type", {"box", "sphere", "cylinder"});
  o.describe_as(std::vector<std::string>{"a box", "a sphere", "a cylinder"}[type]);
  s.center = o.vec3("center");
  switch (type) {
    case 0: {
      s.type = Shape::Type::kBox;
      s.size = o.vec3("size");
      for (int i = 0; i < 3; ++i)
        if (!(s.size[i] > 0.0))
          fail(file, index_path(o.at("size"), i), "expected a positive edge length in m, found " + fmt(s.size[i]));
      break;
    }
    case 1:
      s.type = Shape::Type::kSphere;
      s.radius = o.positive("radius", "radius in m");
      break;
    default: {
      s.type = Shape::Type::kCylinder;
      s.radius = o.positive("radius", "radius in m");
      s.length = o.positive("length", "length in m");
      Vec3 axis = o.vec3("axis", Vec3::UnitZ());
      if (!(axis.norm() > 0.0)) fail(file, o.at("axis"), "expected a non-zero direction, found [0, 0, 0]");
      s.axis = axis.normalized();
      break;
    }
  }
  o.done();
  return s;
}

SimulationDesc read_simulation(const std::string& file, const json* j) {
  SimulationDesc d;
  if (!j) return d;
  Obj o(file, *j, "simulation");
  d.duration = o.positive("duration", "duration in s", d.duration);
  d.haptic_rate = o.positive("haptic_rate", "rate in Hz", d.haptic_rate);
  if (d.haptic_rate > 100000.0) fail(file, o.at("haptic_rate"), "expected at most 100000 Hz, found " + fmt(d.haptic_rate));
  if (o.get("max_substep")) {
    double dt = o.positive("max_substep", "time step in s");
    if (dt > 1.0 / d.haptic_rate)
      fail(file, o.at("max_substep"), "expected at most one tick (" + fmt(1.0 / d.haptic_rate) + " s), found " + fmt(dt));
    d.max_substep = dt;
  }
  d.integrator = static_cast<IntegratorKind>(o.choice("integrator", {"velocity_verlet", "symplectic_euler", "rk2", "split"}, 0));
  if (o.get("implicit_tolerance")) {
    d.implicit_tolerance = o.positive("implicit_tolerance", "relative residual");
    if (d.implicit_tolerance >= 1.0 || d.implicit_tolerance < kFinestTolerance)
      fail(file, o.at("implicit_tolerance"),
           "expected a relative residual from 1e-6 (the float operator's resolution) to below 1, found " + fmt(d.implicit_tolerance));
  }
  if (o.get("implicit_max_iterations")) {
    const double it = o.positive("implicit_max_iterations", "iteration count");
    if (it != std::floor(it) || it > 10000)
      fail(file, o.at("implicit_max_iterations"), "expected a whole number of iterations from 1 to 10000, found " + fmt(it));
    d.implicit_max_iterations = static_cast<int>(it);
  }
  d.gravity = o.vec3("gravity", d.gravity);
  d.gravity_ramp = o.non_negative("gravity_ramp", "ramp time in s", d.gravity_ramp);
  if (const json* settle = o.get("settle")) {
    Obj so(file, *settle, "simulation.settle");
    d.settle = so.positive("duration", "settling time in s");
    if (d.settle * d.haptic_rate > 100000.0)
      fail(file, so.at("duration"), "expected at most 100000 ticks of settling, found " + fmt(d.settle) + " s at " + fmt(d.haptic_rate) + " Hz");
    d.settle_damping = so.positive("damping", "damping rate in 1/s", d.settle_damping);
    so.done();
    if (d.gravity_ramp > 0.0)
      fail(file, o.at("settle"), "settling rests the bodies under whole gravity before time 0; a gravity_ramp would take the "
                                 "gravity away again at time 0: use one or the other");
  }
  d.cfl = o.positive("cfl", "Courant number", d.cfl);
  if (d.cfl > 1.0) fail(file, o.at("cfl"), "expected a Courant number in (0, 1], found " + fmt(d.cfl));
  d.step_policy = static_cast<StepPolicy>(o.choice("step_policy", {"adapt", "refuse"}, 0));
  d.stability = static_cast<StabilityGuard>(o.choice("stability", {"auto", "estimate", "measured"}, 0));
  o.done();
  return d;
}

MaterialDesc read_material(Obj& o, const std::string& name) {
  const std::string& file = o.file();
  MaterialDesc m;
  m.name = name;
  // st_venant_kirchhoff is hookean under its own name (the same law: S = lambda tr E I + 2 mu E)
  const int model = o.choice("model", {"hookean", "organ_paper", "organ_hyperelastic", "neo_hookean", "mooney_rivlin", "st_venant_kirchhoff"}, 0);
  m.model = model == 5 ? MaterialModel::kHookean : static_cast<MaterialModel>(model);
  if (m.model == MaterialModel::kNeoHookean || m.model == MaterialModel::kMooneyRivlin) {
    if (m.model == MaterialModel::kNeoHookean) {  // from E and nu: c10 = mu / 2, K = E / (3 (1 - 2 nu))
      m.youngs_modulus = o.positive("youngs_modulus", "Young's modulus in Pa");
      m.poisson_ratio = o.number("poisson_ratio");
      if (!(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5))
        fail(file, o.at("poisson_ratio"), "expected a Poisson ratio in (-1, 0.5), found " + fmt(m.poisson_ratio));
      m.c10 = m.youngs_modulus / (4.0 * (1.0 + m.poisson_ratio));
      m.bulk_modulus = m.youngs_modulus / (3.0 * (1.0 - 2.0 * m.poisson_ratio));
    } else {
      m.c10 = o.number("c10");
      m.c01 = o.number("c01");
      m.bulk_modulus = o.positive("bulk_modulus", "bulk modulus in Pa");
    }
    m.density = o.positive("density", "density in kg/m^3");
    if (auto problem = check_material(material_law(m)))
      fail(file, o.at(problem->parameter), problem->parameter + " " + problem->message);
    return m;
  }
  if (m.model == MaterialModel::kHookean) {
    m.youngs_modulus = o.positive("youngs_modulus", "Young's modulus in Pa");
    m.poisson_ratio = o.number("poisson_ratio");
    if (!(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5))
      fail(file, o.at("poisson_ratio"), "expected a Poisson ratio in (-1, 0.5), found " + fmt(m.poisson_ratio));
    m.density = o.positive("density", "density in kg/m^3");
    return m;
  }
  // organ laws: Table 1 coefficients from a preset, each of which the file may override
  const OrganPreset* preset = nullptr;
  if (o.get("preset")) preset = o.choice("preset", {"liver", "kidney"}) == 0 ? &kLiverPreset : &kKidneyPreset;
  auto coefficient = [&](const char* key, double preset_value) {
    return preset ? o.number(key, preset_value) : o.number(key);
  };
  m.lambda1 = coefficient("lambda1", preset ? preset->lambda1 : 0.0);
  m.lambda2 = coefficient("lambda2", preset ? preset->lambda2 : 0.0);
  m.lambda3 = coefficient("lambda3", preset ? preset->lambda3 : 0.0);
  if (!(m.lambda1 > 0.0)) fail(file, o.at("lambda1"), "expected a positive coefficient in Pa, found " + fmt(m.lambda1));
  if (!(m.lambda3 > 0.0)) fail(file, o.at("lambda3"), "expected a positive exponent, found " + fmt(m.lambda3));
  m.density = preset ? o.positive("density", "density in kg/m^3", preset->density) : o.positive("density", "density in kg/m^3");
  if (m.model == MaterialModel::kOrganHyperelastic) {
    // default: the bulk modulus of the paper's tensor at rest, eta(0) + 2/3 mu = 4 l1 l3^2 + 8/3 l2
    const double paper_bulk = 4.0 * m.lambda1 * m.lambda3 * m.lambda3 + 8.0 / 3.0 * m.lambda2;
    m.bulk_modulus = o.number("bulk_modulus", paper_bulk);
  }
  if (auto problem = check_material(material_law(m))) {
    const bool explicit_key = o.has(problem->parameter);
    const std::string value = problem->parameter == "bulk_modulus" ? fmt(m.bulk_modulus)
                              : problem->parameter == "lambda1"    ? fmt(m.lambda1)
                                                                   : fmt(m.lambda2);
    if (explicit_key || !preset) fail(file, o.at(problem->parameter), problem->parameter + " = " + value + " " + problem->message);
    fail(file, o.at("preset"), std::string("preset \"") + preset->name + "\" (" + problem->parameter + " = " + value + ") " +
                                   problem->message);
  }
  return m;
}

std::vector<MaterialDesc> read_materials(const std::string& file, const json& j) {
  if (!j.is_object()) fail(file, "materials", "expected an object of named materials, found " + found(j));
  std::vector<MaterialDesc> out;
  for (auto it = j.begin(); it != j.end(); ++it) {
    Obj o(file, it.value(), join("materials", it.key()));
    out.push_back(read_material(o, it.key()));
    o.done();
  }
  return out;
}

ElasticityDesc read_elasticity(const std::string& file, const json* j) {
  ElasticityDesc d;
  if (!j) return d;
  Obj o(file, *j, "elasticity");
  d.enabled = o.boolean("enabled", d.enabled);
  d.kernel = static_cast<KernelKind>(o.choice("kernel", {"spiky", "cubic_spline", "wendland_c2"}, 0));
  d.support = o.positive("support", "ratio of kernel support to spacing", d.support);
  if (d.support < 1.2 || d.support > 5.0)
    fail(file, o.at("support"), "expected a support between 1.2 and 5 spacings (a particle needs neighbours, and cost grows as its cube), found " + fmt(d.support));
  // the order by name, true (linear, Bonet-Lok) or false (none); absent: quadratic
  if (const json* c = o.get("correction"); c && c->is_string()) {
    d.correction_order = o.choice("correction", {"linear", "quadratic"}) + 1;
  } else if (c && !c->is_boolean()) {
    fail(file, o.at("correction"), "expected true, false, \"linear\" or \"quadratic\", found " + found(*c));
  } else if (c) {
    d.correction = o.boolean("correction", d.correction), d.correction_order = 1;
  }
  // absent: the second-order rule where the correction is quadratic (its fit gives the strain's gradient)
  const bool quadratic = d.correction && d.correction_order == 2;
  d.second_order_quadrature = o.choice("quadrature", {"midpoint", "second_order"}, quadratic ? 1 : 0) == 1;
  if (d.second_order_quadrature && !(d.correction && d.correction_order == 2))
    fail(file, o.at("quadrature"), "\"second_order\" needs \"correction\": \"quadratic\", whose quadratic fit gives the strain's gradient");
  d.kernel_sum_volumes = o.choice("volumes", {"lattice", "kernel_sum"}, 0) == 1;
  d.strain = static_cast<StrainMeasure>(o.choice("strain", {"green", "paper"}, 0));
  d.hourglass = o.non_negative("hourglass", "penalty coefficient", d.hourglass);
  d.xsph = o.non_negative("xsph", "smoothing factor", d.xsph);
  if (d.xsph > 1.0) fail(file, o.at("xsph"), "expected an XSPH factor in [0, 1], found " + fmt(d.xsph));
  d.damping = o.non_negative("damping", "damping rate in 1/s", d.damping);
  d.inversion_clamp = o.non_negative("inversion_clamp", "smallest principal stretch", d.inversion_clamp);
  if (d.inversion_clamp > 0.9)
    fail(file, o.at("inversion_clamp"), "expected a principal stretch in [0, 0.9] (0: the laws as written, inversion stops the run), found " + fmt(d.inversion_clamp));
  d.stiffening_cap = o.non_negative("stiffening_cap", "stiffening factor", d.stiffening_cap);
  if (d.stiffening_cap > 0.0 && d.stiffening_cap < 2.0)
    fail(file, o.at("stiffening_cap"), "expected a stiffening factor of at least 2, or 0 for the laws as written, found " + fmt(d.stiffening_cap));
  o.done();
  return d;
}

// A probe's "name", which names CSV columns: non-empty, without commas, quotes or spaces, and unique
// among `names` (the probes of its kind).
std::string read_column_name(Obj& o, std::set<std::string>& names, const std::string& kind) {
  const std::string name = o.string("name");
  if (name.empty() || name.find_first_of(", \"\n") != std::string::npos)
    fail(o.file(), o.at("name"), "expected a non-empty name without commas, quotes or spaces, found \"" + name + "\"");
  if (!names.insert(name).second) fail(o.file(), o.at("name"), "expected a unique " + kind + " name, found \"" + name + "\" twice");
  return name;
}

void read_region(Obj& o, RegionSelection& r, const std::set<std::string>& bodies) {
  r.json_path = o.path();
  r.body = o.string("body", std::string());
  if (!r.body.empty() && !bodies.count(r.body))
    fail(o.file(), o.at("body"), "expected the name of a body, found \"" + r.body + "\"");
  r.region = read_shape(o.file(), o.require("region"), o.at("region"));
}

// An organ body's source ("volume" or "mesh") and its preparation settings.
OrganRecipe read_organ(Obj& b, const std::string& directory) {
  const std::string& file = b.file();
  OrganRecipe r;
  OrganSource& src = r.source;
  const bool volume = b.has("volume");
  Obj v(file, b.require(volume ? "volume" : "mesh"), b.at(volume ? "volume" : "mesh"));
  src.kind = volume ? OrganSource::kVolume : OrganSource::kMesh;
  src.file = (std::filesystem::path(directory) / v.string("file")).lexically_normal().string();
  if (volume) {
    src.series = v.string("series", "");
    src.allow_gaps = v.boolean("allow_gaps", false);
    if (v.has("label") == v.has("window"))
      fail(file, v.path(), "expected exactly one of \"label\" (a label value) or \"window\" ([low, high], e.g. HU)");
    if (v.has("label")) {
      const double label = v.number("label");
      if (label != std::floor(label) || label < 0 || label > 1e6)
        fail(file, v.at("label"), "expected a non-negative whole label value, found " + fmt(label));
      src.label = static_cast<int>(label);
    } else {
      const json& w = v.require("window");
      if (!w.is_array() || w.size() != 2 || !w[0].is_number() || !w[1].is_number())
        fail(file, v.at("window"), "expected [low, high] (two numbers), found " + found(w));
      WindowSelection sel;
      sel.lo = w[0].get<double>(), sel.hi = w[1].get<double>();
      if (!(sel.lo <= sel.hi)) fail(file, v.at("window"), "expected low <= high, found [" + fmt(sel.lo) + ", " + fmt(sel.hi) + "]");
      sel.component = static_cast<WindowSelection::Component>(v.choice("component", {"all", "largest", "seed"}, 1));
      if (sel.component == WindowSelection::kSeed) sel.seed = v.vec3("seed");
      else if (v.has("seed")) fail(file, v.at("seed"), "a seed needs \"component\": \"seed\"");
      src.window = sel;
    }
    auto radius = [&](const char* key) {
      const double x = v.non_negative(key, "radius in voxels", 0);
      if (x != std::floor(x) || x > 50) fail(file, v.at(key), "expected a whole radius of 0 to 50 voxels, found " + fmt(x));
      return static_cast<int>(x);
    };
    src.opening = radius("opening");
    src.closing = radius("closing");
    if (const json* crop = v.get("crop")) {
      Obj c(file, *crop, v.at("crop"));
      const Vec3 centre = c.vec3("center"), size = c.vec3("size");
      if (!(size.array() > 0.0).all()) fail(file, c.at("size"), "expected a positive size in m on every axis");
      c.done();
      src.crop = OrganSource::Box{centre - 0.5 * size, centre + 0.5 * size};
    }
  } else {
    src.mesh_scale = v.positive("scale", "scale from the file's units to m", 1e-3);
    src.voxel = v.non_negative("voxel", "voxel edge in m", 0.0);
  }
  v.done();
  if (b.has("spacing") == b.has("particles"))
    fail(file, b.path(), "an organ body needs exactly one of \"spacing\" (m) or \"particles\" (a target count)");
  if (b.has("spacing")) {
    r.spacing = b.positive("spacing", "particle spacing in m");
  } else {
    const double n = b.positive("particles", "particle count");
    if (n != std::floor(n) || n > 2e9) fail(file, b.at("particles"), "expected a whole number of particles up to 2e9, found " + fmt(n));
    r.particles = static_cast<long long>(n);
  }
  r.near_surface = b.boolean("near_surface", false);
  if (b.has("lattice_anchor")) r.lattice_anchor = b.vec3("lattice_anchor");
  if (const json* surface = b.get("surface")) {
    Obj o(file, *surface, b.at("surface"));
    const double smoothing = o.non_negative("smoothing", "number of Taubin iterations", r.smoothing);
    if (smoothing != std::floor(smoothing) || smoothing > 1000) fail(file, o.at("smoothing"), "expected a whole number up to 1000, found " + fmt(smoothing));
    r.smoothing = static_cast<int>(smoothing);
    r.blur_voxels = o.non_negative("blur_voxels", "Gaussian sigma in voxels", r.blur_voxels);
    if (r.blur_voxels > 10) fail(file, o.at("blur_voxels"), "expected a sigma from 0 (the binary mask) to 10 voxels, found " + fmt(r.blur_voxels));
    const double triangles = o.non_negative("triangles", "triangle count", 0);
    if (triangles != std::floor(triangles) || (triangles > 0 && triangles < 8) || triangles > 1e8)
      fail(file, o.at("triangles"), "expected 0 (keep all) or a whole count from 8 to 1e8, found " + fmt(triangles));
    r.triangles = static_cast<long long>(triangles);
    r.skin_support = o.positive("skin_support", "skin kernel support in spacings", r.skin_support);
    o.done();
  }
  return r;
}

// The "render" section: frames drawn off-screen through EGL (see include/lapsph/render/render.h).
RenderDesc read_render(const std::string& file, const json* j) {
  RenderDesc d;
  if (!j) return d;
  d.enabled = true;
  d.json_path = "render";
  Obj o(file, *j, "render");
  auto pixels = [&](const char* key, int fallback) {
    const double x = o.number(key, fallback);
    if (x != std::floor(x) || x < 1 || x > 8192)
      fail(file, o.at(key), "expected a whole number of pixels from 1 to 8192, found " + fmt(x));
    return static_cast<int>(x);
  };
  d.width = pixels("width", d.width);
  d.height = pixels("height", d.height);
  d.png = o.boolean("png", d.png);
  d.video = o.string("video", "");
  if (!d.video.empty()) {
    const auto ext = std::filesystem::path(d.video).extension().string();
    if (ext != ".mp4" && ext != ".avi") fail(file, o.at("video"), "expected a file name ending .mp4 or .avi, found \"" + d.video + "\"");
    if (std::filesystem::path(d.video).has_parent_path()) fail(file, o.at("video"), "expected a file name (it is written into the output folder), found \"" + d.video + "\"");
  }
  d.organs = o.boolean("organs", d.organs);
  if (const json* t = o.get("triangles")) {
    if (t->is_string()) {
      d.triangles = o.choice("triangles", {"auto", "all"}) == 0 ? RenderDesc::kAutoTriangles : 0;
    } else {
      const double x = o.number("triangles");
      if (x != std::floor(x) || x < 100 || x > 1e8)
        fail(file, o.at("triangles"), "expected \"auto\", \"all\" or a whole number of triangles from 100 to 1e8, found " + fmt(x));
      d.triangles = static_cast<long long>(x);
    }
  }
  d.skinning = static_cast<RenderDesc::Skinning>(o.choice("skinning", {"cpu", "gpu"}, 0));
  if (o.get("skinning_order")) {
    const double order = o.number("skinning_order");
    if (order != 0.0 && order != 1.0) fail(file, o.at("skinning_order"), "expected 0 (eq. 12) or 1 (with each particle's F), found " + fmt(order));
    d.skinning_order = static_cast<int>(order);
  }
  d.particles = static_cast<RenderDesc::ParticleView>(o.choice("particles", {"none", "strain", "stress"}, 0));
  d.grid = o.boolean("grid", d.grid);
  d.force_arrow = o.boolean("force_arrow", d.force_arrow);
  d.contacts = o.boolean("contacts", d.contacts);
  if (const json* c = o.get("camera")) {
    Obj cam(file, *c, o.at("camera"));
    CameraDesc& k = d.camera;
    k.json_path = cam.path();
    k.kind = static_cast<CameraDesc::Kind>(cam.choice("type", {"laparoscope", "free"}));
    k.fov_deg = cam.positive("fov", "field of view in degrees", k.fov_deg);
    if (k.fov_deg >= 170) fail(file, cam.at("fov"), "expected a field of view under 170 degrees, found " + fmt(k.fov_deg));
    if (k.kind == CameraDesc::kLaparoscope) {
      k.optic_deg = cam.number("optic", 0.0);
      if (k.optic_deg != 0.0 && k.optic_deg != 30.0) fail(file, cam.at("optic"), "expected a 0 or 30 degree optic, found " + fmt(k.optic_deg));
      k.light_range = cam.positive("light_range", "distance in m", k.light_range);
    }
    if (k.kind == CameraDesc::kLaparoscope && cam.get("instrument")) {
      k.instrument = cam.string("instrument");
      for (const char* own : {"trocar", "direction", "up", "keyframes"})
        if (cam.get(own)) fail(file, cam.at(own), std::string("a scope carried by an instrument takes its ") + own + " from the instrument \"" + k.instrument + "\"");
      k.keyframes.push_back({});
    } else if (k.kind == CameraDesc::kLaparoscope) {
      k.trocar = cam.vec3("trocar");
      k.direction = cam.vec3("direction", k.direction);
      if (!(k.direction.norm() > 0)) fail(file, cam.at("direction"), "expected a non-zero direction");
      k.direction.normalize();
      k.up = cam.vec3("up", k.up);
      if ((k.up - k.up.dot(k.direction) * k.direction).norm() < 1e-6 * k.up.norm() || !(k.up.norm() > 0))
        fail(file, cam.at("up"), "expected an up vector that is not along the shaft direction");
      const json& keys = array_at(cam, "keyframes", false);
      for (std::size_t i = 0; i < keys.size(); ++i) {
        Obj f(file, keys[i], index_path(cam.at("keyframes"), i));
        ScopeKeyframe kf;
        kf.time = f.non_negative("time", "time in s", 0.0);
        kf.insertion = f.non_negative("insertion", "depth in m", kf.insertion);
        kf.pitch = f.number("pitch", 0.0);
        kf.yaw = f.number("yaw", 0.0);
        kf.roll = f.number("roll", 0.0);
        for (double a : {kf.pitch, kf.yaw})
          if (std::abs(a) > 1.4) fail(file, f.path(), "expected pivot angles within +-1.4 rad (80 degrees) of the trocar axis");
        f.done();
        if (!k.keyframes.empty() && !(kf.time > k.keyframes.back().time))
          fail(file, f.at("time"), "keyframes must be in increasing time order: " + fmt(kf.time) + " s follows " + fmt(k.keyframes.back().time) + " s");
        k.keyframes.push_back(kf);
      }
      if (k.keyframes.empty()) k.keyframes.push_back({});
    } else {
      k.eye = cam.vec3("eye");
      k.target = cam.vec3("target");
      k.up = cam.vec3("up", Vec3(0, 0, 1));
      if (!((k.target - k.eye).norm() > 0)) fail(file, cam.at("target"), "expected a target away from the eye");
      if ((k.target - k.eye).normalized().cross(k.up).norm() < 1e-6) fail(file, cam.at("up"), "expected an up vector that is not along the view");
    }
    cam.done();
  } else {
    fail(file, o.at("camera"), "missing; a render section needs a camera (\"laparoscope\" or \"free\")");
  }
  o.done();
  return d;
}

Vec3 unit_direction(Obj& o, const std::string& key, const Vec3& fallback) {
  Vec3 d = o.vec3(key, fallback);
  if (!(d.norm() > 0.0)) fail(o.file(), o.at(key), "expected a non-zero direction, found [0, 0, 0]");
  return d.normalized();
}

double degrees(Obj& o, const std::string& key, double fallback_rad) {
  return o.number(key, fallback_rad * 180.0 / M_PI) * M_PI / 180.0;
}

InstrumentPartDesc read_part(const std::string& file, const json& j, const std::string& path, const std::string& directory) {
  Obj o(file, j, path, "an instrument part");
  InstrumentPartDesc p;
  p.json_path = path;
  if (o.has("mesh") == o.has("sphere")) fail(file, path, "expected exactly one of \"mesh\" (a closed mesh file) or \"sphere\"");
  if (o.has("mesh")) {
    p.kind = InstrumentPartDesc::kMesh;
    p.file = (std::filesystem::path(directory) / o.string("mesh")).lexically_normal().string();
    p.scale = o.positive("scale", "scale from file units to m", p.scale);
  } else {
    p.kind = InstrumentPartDesc::kSphere;
    Obj sp(file, o.require("sphere"), o.at("sphere"), "a sphere part");
    p.radius = sp.positive("radius", "radius in m");
    p.center = sp.vec3("center", Vec3::Zero());
    sp.done();
  }
  p.jaw = static_cast<JawSide>(o.choice("jaw", {"none", "left", "right"}, 0));
  o.done();
  return p;
}

std::vector<InstrumentDesc> read_instruments(const std::string& file, Obj& root, const std::string& directory,
                                             const std::set<std::string>& body_names) {
  std::vector<InstrumentDesc> out;
  std::set<std::string> names;
  const json& list = array_at(root, "instruments", false);
  for (std::size_t i = 0; i < list.size(); ++i) {
    Obj o(file, list[i], index_path("instruments", i), "an instrument");
    InstrumentDesc d;
    d.json_path = o.path();
    d.name = o.string("name");
    if (d.name.empty() || d.name.find_first_of(", \"\n") != std::string::npos)
      fail(file, o.at("name"), "expected a non-empty name without commas, quotes or spaces, found \"" + d.name + "\"");
    if (!names.insert(d.name).second || body_names.count(d.name))
      fail(file, o.at("name"), "expected a name no other instrument or body has, found \"" + d.name + "\"");
    const json& parts = array_at(o, "parts", true);
    if (parts.empty()) fail(file, o.at("parts"), "expected at least one part, found an empty array");
    for (std::size_t k = 0; k < parts.size(); ++k) d.parts.push_back(read_part(file, parts[k], index_path(o.at("parts"), k), directory));
    d.trocar = o.vec3("trocar");
    d.direction = unit_direction(o, "direction", d.direction);
    d.up = o.vec3("up", d.up);
    if (!(d.up.norm() > 0) || (d.up - d.up.dot(d.direction) * d.direction).norm() < 1e-6 * d.up.norm())
      fail(file, o.at("up"), "expected an up vector that is not along the shaft direction");
    d.spacing = o.positive("spacing", "surface particle spacing in m", d.spacing);
    if (const json* r = o.get("jaw_range_deg")) {
      if (!r->is_array() || r->size() != 2 || !(*r)[0].is_number() || !(*r)[1].is_number())
        fail(file, o.at("jaw_range_deg"), "expected [min, max] in degrees, found " + found(*r));
      d.jaw_min = (*r)[0].get<double>() * M_PI / 180.0;
      d.jaw_max = (*r)[1].get<double>() * M_PI / 180.0;
      if (!(d.jaw_min >= 0.0) || !(d.jaw_max >= d.jaw_min) || d.jaw_max > M_PI)
        fail(file, o.at("jaw_range_deg"), "expected 0 <= min <= max <= 180 degrees, found [" + fmt((*r)[0].get<double>()) +
                                              ", " + fmt((*r)[1].get<double>()) + "]");
    }
    d.grasp_below = degrees(o, "grasp_below_deg", d.grasp_below);
    d.friction = o.non_negative("friction", "Coulomb friction coefficient", d.friction);
    d.holding_force = o.positive("holding_force", "grasp holding force in N", d.holding_force);
    d.held_tissue_clearance = o.non_negative("held_tissue_clearance", "lattice spacings", d.held_tissue_clearance);
    if (d.held_tissue_clearance > 1.0)
      fail(file, o.at("held_tissue_clearance"), "expected at most 1 lattice spacing, found " + fmt(d.held_tissue_clearance));
    d.held_tissue_rigid = o.choice("held_tissue", {"elastic", "rigid"}, 0) == 1;
    const json& keys = array_at(o, "keyframes", true);
    if (keys.empty()) fail(file, o.at("keyframes"), "expected at least one keyframe, found an empty array");
    for (std::size_t k = 0; k < keys.size(); ++k) {
      Obj f(file, keys[k], index_path(o.at("keyframes"), k), "an instrument keyframe");
      ToolKeyframe kf;
      kf.time = f.non_negative("time", "time in s", 0.0);
      kf.insertion = f.number("insertion", kf.insertion);
      if (!std::isfinite(kf.insertion)) fail(file, f.at("insertion"), "expected a finite depth in m");
      kf.pitch = f.number("pitch", 0.0);
      kf.yaw = f.number("yaw", 0.0);
      kf.roll = f.number("roll", 0.0);
      for (const char* key : {"pitch", "yaw"})
        if (std::abs(key[0] == 'p' ? kf.pitch : kf.yaw) > 1.4)
          fail(file, f.at(key), "expected a pivot angle within +-1.4 rad (80 degrees) of the trocar axis, found " +
                                    fmt(key[0] == 'p' ? kf.pitch : kf.yaw));
      const double jaw_deg = f.number("jaw_deg", d.jaw_min * 180.0 / M_PI);
      kf.jaw = jaw_deg * M_PI / 180.0;
      if (kf.jaw < d.jaw_min - 1e-12 || kf.jaw > d.jaw_max + 1e-12)
        fail(file, f.at("jaw_deg"), "expected a jaw opening within the instrument's jaw_range_deg [" + fmt(d.jaw_min * 180.0 / M_PI) +
                                        ", " + fmt(d.jaw_max * 180.0 / M_PI) + "], found " + fmt(jaw_deg));
      f.done();
      if (!d.keyframes.empty() && !(kf.time > d.keyframes.back().time))
        fail(file, f.at("time"), "keyframes must be in increasing time order: " + fmt(kf.time) + " s follows " +
                                     fmt(d.keyframes.back().time) + " s");
      d.keyframes.push_back(kf);
    }
    o.done();
    out.push_back(std::move(d));
  }
  return out;
}

std::vector<EnvironmentDesc> read_environment(const std::string& file, Obj& root, const std::string& directory) {
  std::vector<EnvironmentDesc> out;
  const json& list = array_at(root, "environment", false);
  for (std::size_t i = 0; i < list.size(); ++i) {
    Obj o(file, list[i], index_path("environment", i), "static rigid geometry");
    EnvironmentDesc d;
    d.json_path = o.path();
    d.name = o.string("name", "environment" + std::to_string(i));
    d.file = (std::filesystem::path(directory) / o.string("mesh")).lexically_normal().string();
    d.scale = o.positive("scale", "scale from file units to m", d.scale);
    o.done();
    out.push_back(std::move(d));
  }
  return out;
}

ContactDesc read_contact(const std::string& file, const json* j) {
  ContactDesc d;
  if (!j) return d;
  Obj o(file, *j, "contact");
  d.enabled = o.boolean("enabled", d.enabled);
  d.organ_friction = o.non_negative("organ_friction", "Coulomb friction coefficient", d.organ_friction);
  if (const json* k = o.get("organ_stiffness")) {
    const std::string what = "\"rigid\", \"tissue\" or a stiffness in N/m per particle pair";
    if (k->is_string() && k->get<std::string>() == "rigid") d.organ_stiffness = 0.0;
    else if (k->is_string() && k->get<std::string>() == "tissue") d.organ_stiffness = ContactDesc::kTissue;
    else if (k->is_string()) fail(file, o.at("organ_stiffness"), "expected " + what + ", found " + found(*k));
    else d.organ_stiffness = o.positive("organ_stiffness", what);
  }
  d.pressure_mask = o.boolean("pressure_mask", d.pressure_mask);
  if (const json* v = o.get("depenetration_speed")) {
    const std::string what = "a speed in m/s or \"unlimited\"";
    if (v->is_string() && v->get<std::string>() == "unlimited") d.depenetration_speed = std::numeric_limits<double>::infinity();
    else if (v->is_string()) fail(file, o.at("depenetration_speed"), "expected " + what + ", found " + found(*v));
    else d.depenetration_speed = o.positive("depenetration_speed", what);
  }
  o.done();
  return d;
}

HapticsDesc read_haptics(const std::string& file, const json* j, const std::string& directory) {
  HapticsDesc d;
  if (!j) return d;
  Obj o(file, *j, "haptics");
  d.max_force = o.positive("max_force", "device force limit in N", d.max_force);
  d.max_rate = o.positive("max_rate", "force rate limit in N/s", d.max_rate);
  d.ramp = o.non_negative("ramp", "ramp-in time in s", d.ramp);
  d.fade = o.positive("fade", "fade-out time in s", d.fade);
  d.stall = o.positive("stall", "wall time in s without a tick before the force fades (real time)", d.stall);
  d.environment_stiffness = o.non_negative("environment_stiffness", "stiffness in N/m", d.environment_stiffness);
  if (o.has("replay")) d.replay = (std::filesystem::path(directory) / o.string("replay")).lexically_normal().string();
  if (o.has("device")) {
    d.device = o.string("device");
    if (d.device.rfind("igtl:", 0) != 0) fail(file, o.at("device"), "expected \"igtl:PORT\" or \"igtl:localhost:PORT\", found \"" + d.device + "\"");
    if (!d.replay.empty()) fail(file, o.at("device"), "a scene is driven by a recording (replay) or a live device, not both");
  }
  d.device_timeout = o.positive("device_timeout", "time in s", d.device_timeout);
  d.device_scale = o.positive("device_scale", "m per unit", d.device_scale);
  o.done();
  return d;
}

OutputDesc read_outputs(const std::string& file, const json* j, double haptic_rate) {
  OutputDesc d;
  if (!j) return d;
  Obj o(file, *j, "outputs");
  d.frame_rate = o.positive("frame_rate", "rate in Hz", d.frame_rate);
  double k = haptic_rate / d.frame_rate;
  if (k < 1.0 - 1e-9 || std::abs(k - std::round(k)) > 1e-9 * k)
    fail(file, o.at("frame_rate"), "expected a rate that divides simulation.haptic_rate (" + fmt(haptic_rate) +
                                       " Hz) into a whole number of ticks, found " + fmt(d.frame_rate) + " Hz (" + fmt(k) + " ticks)");
  d.probes_csv = o.boolean("probes_csv", d.probes_csv);
  d.reactions_csv = o.boolean("reactions_csv", d.reactions_csv);
  d.particles_vtk = o.boolean("particles_vtk", d.particles_vtk);
  d.surfaces_vtk = o.boolean("surfaces_vtk", d.surfaces_vtk);
  o.done();
  return d;
}

// Objects and arrays nested deeper than a scene ever needs (its deepest is about 6) are refused
// while parsing: a hostile file nested 100,000 deep would otherwise cost time quadratic in the depth.
constexpr std::size_t kMaxSceneDepth = 64;
struct TooDeep {
  std::string path;
};

// Tracks the path of every object and array while parsing, to report duplicate keys by path.
class DuplicateKeyCheck {
 public:
  explicit DuplicateKeyCheck(std::string* first) : first_(first) {}
  bool operator()(int depth, json::parse_event_t e, json& value) {
    using E = json::parse_event_t;
    if (depth > static_cast<int>(kMaxSceneDepth) || stack_.size() >= kMaxSceneDepth) throw TooDeep{stack_.empty() ? "" : stack_.back().path};
    if (e == E::object_start || e == E::array_start) {
      std::string path = child_path();
      stack_.push_back({e == E::object_start, path, {}, -1, ""});
    } else if (e == E::object_end || e == E::array_end) {
      if (!stack_.empty()) stack_.pop_back();
    } else if (e == E::key) {
      Frame& top = stack_.back();
      std::string key = value.get<std::string>();
      if (!top.keys.insert(key).second && first_->empty()) *first_ = join(top.path, key);
      top.last_key = key;
    } else if (e == E::value) {
      if (!stack_.empty() && !stack_.back().is_object) ++stack_.back().index;
    }
    return true;
  }

 private:
  struct Frame {
    bool is_object;
    std::string path;
    std::set<std::string> keys;
    long index;
    std::string last_key;
  };
  std::string child_path() {
    if (stack_.empty()) return "";
    Frame& p = stack_.back();
    if (p.is_object) return join(p.path, p.last_key);
    return index_path(p.path, static_cast<std::size_t>(++p.index));
  }
  std::vector<Frame> stack_;
  std::string* first_;
};

// The "task" section (include/lapsph/build/task.h): goals and limits; bodies are checked by name
// here, instruments and target regions when the task is built.
TaskDesc read_task(const std::string& file, const json& j, const std::set<std::string>& bodies) {
  Obj o(file, j, "task", "a task");
  TaskDesc t;
  t.name = o.string("name", "task");
  t.instrument = o.string("instrument", "");
  t.in_order = o.choice("order", {"sequence", "any"}, 0) == 0;
  t.end_run = o.boolean("end_run", t.end_run);
  auto body_name = [&](Obj& g, const std::string& key) {
    const std::string name = g.string(key);
    if (!bodies.count(name)) fail(file, g.at(key), "expected the name of a body, found \"" + name + "\"");
    return name;
  };
  const json& goals = array_at(o, "goals", true);
  if (goals.empty()) fail(file, o.at("goals"), "expected at least one goal, found an empty array");
  std::set<std::string> names;
  for (std::size_t i = 0; i < goals.size(); ++i) {
    Obj g(file, goals[i], index_path(o.at("goals"), i), "a goal");
    TaskGoalDesc d;
    d.json_path = g.path();
    d.kind = static_cast<TaskGoalDesc::Kind>(g.choice("type", {"touch", "lift", "view"}));
    d.name = g.string("name", "goal " + std::to_string(i + 1));
    if (!names.insert(d.name).second) fail(file, g.at("name"), "expected a unique goal name, found \"" + d.name + "\" twice");
    d.point = g.vec3("point");
    d.hold = g.non_negative("hold", "time in s", 0.0);
    if (d.kind == TaskGoalDesc::kView) {
      d.angle = degrees(g, "angle_deg", d.angle);
      d.horizon = degrees(g, "horizon_deg", d.horizon);
      if (!(d.angle > 0.0 && d.angle < M_PI / 2)) fail(file, g.at("angle_deg"), "expected an angle between 0 and 90 degrees, found " + fmt(d.angle * 180 / M_PI));
      if (!(d.horizon > 0.0 && d.horizon <= M_PI)) fail(file, g.at("horizon_deg"), "expected an angle between 0 and 180 degrees, found " + fmt(d.horizon * 180 / M_PI));
    } else {
      d.body = body_name(g, "body");
      d.radius = g.positive("radius", "target radius in m", d.radius);
    }
    if (d.kind == TaskGoalDesc::kTouch && g.has("force")) {
      const json& f = g.require("force");
      if (!f.is_array() || f.size() != 2 || !f[0].is_number() || !f[1].is_number() || !(f[0].get<double>() >= 0.0) ||
          !(f[1].get<double>() > f[0].get<double>()) || !std::isfinite(f[1].get<double>()))
        fail(file, g.at("force"), "expected a force window [min, max] in N with 0 <= min < max, found " + found(f));
      d.force_min = f[0].get<double>(), d.force_max = f[1].get<double>();
    }
    if (d.kind == TaskGoalDesc::kLift) d.distance = g.positive("distance", "lift distance in m");
    g.done();
    t.goals.push_back(d);
  }
  if (const json* l = o.get("limits")) {
    Obj lim(file, *l, o.at("limits"), "task limits");
    if (lim.has("time")) t.time_limit = lim.positive("time", "time limit in s");
    if (lim.has("force")) t.force_limit = lim.positive("force", "tissue force ceiling in N");
    t.force_grace = lim.non_negative("force_grace", "time in s", t.force_grace);
    const json& forbidden = array_at(lim, "forbidden", false);
    for (std::size_t i = 0; i < forbidden.size(); ++i) {
      const std::string path = index_path(lim.at("forbidden"), i);
      if (!forbidden[i].is_string()) fail(file, path, "expected the name of a body, found " + found(forbidden[i]));
      const std::string name = forbidden[i].get<std::string>();
      if (!bodies.count(name)) fail(file, path, "expected the name of a body, found \"" + name + "\"");
      t.forbidden.push_back(name);
    }
    if (lim.has("grasp_losses")) {
      const double n = lim.non_negative("grasp_losses", "number of slipped grasps allowed", 0.0);
      if (n != std::floor(n) || n > 1e6) fail(file, lim.at("grasp_losses"), "expected a whole number, found " + fmt(n));
      t.grasp_losses = static_cast<int>(n);
    }
    if (const json* dmg = lim.get("damage")) {
      Obj d(file, *dmg, lim.at("damage"), "a damage limit");
      t.damage.enabled = true;
      t.damage.strain = d.positive("strain", "Green strain", t.damage.strain);
      t.damage.volume = d.non_negative("volume", "tissue volume in m^3", t.damage.volume);
      t.damage.time = d.non_negative("time", "time in s", t.damage.time);
      d.done();
    }
    lim.done();
  }
  o.done();
  return t;
}

SceneDesc read_scene(const std::string& text, const std::string& file) {
  std::string duplicate;
  json root;
  try {
    root = json::parse(text, DuplicateKeyCheck(&duplicate), /*allow_exceptions=*/true, /*ignore_comments=*/true);
  } catch (const json::parse_error& e) {
    std::string what = e.what();
    auto at = what.find("parse error");
    what = at == std::string::npos ? what : what.substr(at);
    fail(file, "", "malformed JSON: " + what);
  } catch (const json::out_of_range& e) {  // a number beyond a double's range, such as 1e400
    std::string what = e.what();
    auto at = what.find("number overflow");
    fail(file, "", "malformed JSON: " + (at == std::string::npos ? what : what.substr(at)) + " (beyond the range of a double)");
  } catch (const TooDeep& e) {
    fail(file, e.path, "objects and arrays are nested more than " + std::to_string(kMaxSceneDepth) + " deep; a scene needs far fewer");
  }
  if (!duplicate.empty()) fail(file, duplicate, "duplicate key; each key may appear once in an object");

  SceneDesc s;
  s.file = file;
  s.directory = std::filesystem::path(file).parent_path().string();
  Obj o(file, root, "");
  std::string format = o.string("format");
  if (format != kSceneFormat) fail(file, "format", std::string("expected \"") + kSceneFormat + "\", found \"" + format + "\"");
  double version = o.number("version");
  if (version != kSceneVersion)
    fail(file, "version", "expected " + std::to_string(kSceneVersion) + " (the version this lapsph reads), found " + fmt(version));
  s.version = kSceneVersion;
  s.name = o.string("name", std::filesystem::path(file).stem().string());
  s.simulation = read_simulation(file, o.get("simulation"));
  s.elasticity = read_elasticity(file, o.get("elasticity"));
  s.materials = read_materials(file, o.require("materials"));

  std::set<std::string> body_names;
  const json& bodies = array_at(o, "bodies", true);
  if (bodies.empty()) fail(file, "bodies", "expected at least one body, found an empty array");
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    Obj b(file, bodies[i], index_path("bodies", i));
    BodyDesc d;
    d.json_path = b.path();
    d.name = b.string("name");
    if (d.name.empty()) fail(file, b.at("name"), "expected a non-empty name, found \"\"");
    if (!body_names.insert(d.name).second) fail(file, b.at("name"), "expected a unique body name, found \"" + d.name + "\" twice");
    d.material = b.string("material");
    for (std::size_t m = 0; m < s.materials.size(); ++m)
      if (s.materials[m].name == d.material) d.material_index = static_cast<int>(m);
    if (d.material_index < 0) {
      std::vector<std::string> names;
      for (auto& m : s.materials) names.push_back(m.name);
      fail(file, b.at("material"), "expected one of the materials " + Obj::list(names) + ", found \"" + d.material + "\"");
    }
    const int kinds = b.has("shape") + b.has("volume") + b.has("mesh") + b.has("model");
    if (kinds != 1)
      fail(file, d.json_path, "expected exactly one of \"shape\" (a primitive), \"volume\" (an organ from a CT or label map), "
                              "\"mesh\" (an organ from a closed surface mesh) or \"model\" (a file made by `lapsph prepare`)");
    if (b.has("shape")) {
      d.spacing = b.positive("spacing", "particle spacing in m");
      d.shape = read_shape(file, b.require("shape"), b.at("shape"));
    } else if (b.has("model")) {
      d.model_file = (std::filesystem::path(s.directory) / b.string("model")).lexically_normal().string();
    } else {
      d.organ = read_organ(b, s.directory);
      d.spacing = d.organ->spacing;
      d.particles = d.organ->particles;
    }
    d.velocity = b.vec3("velocity", Vec3::Zero());
    if (b.has("color")) {
      const Vec3 c = b.vec3("color");
      if ((c.array() < 0).any() || (c.array() > 1).any()) fail(file, b.at("color"), "expected red, green and blue in [0, 1]");
      d.color = c;
    }
    b.done();
    s.bodies.push_back(d);
  }

  const json& fixed = array_at(o, "fixed", false);
  for (std::size_t i = 0; i < fixed.size(); ++i) {
    Obj f(file, fixed[i], index_path("fixed", i));
    FixedDesc d;
    read_region(f, d, body_names);
    const std::string axes = f.string("axes", "xyz");
    d.axes = 0;
    for (char a : axes) {
      if (a < 'x' || a > 'z' || (d.axes & (1u << (a - 'x'))))
        fail(file, f.at("axes"), "expected distinct axes from \"xyz\" (for example \"z\"), found \"" + axes + "\"");
      d.axes |= static_cast<std::uint8_t>(1u << (a - 'x'));
    }
    if (d.axes == 0) fail(file, f.at("axes"), "expected at least one axis from \"xyz\", found \"\"");
    f.done();
    s.fixed.push_back(d);
  }

  const json& loads = array_at(o, "loads", false);
  for (std::size_t i = 0; i < loads.size(); ++i) {
    Obj l(file, loads[i], index_path("loads", i));
    LoadDesc d;
    read_region(l, d, body_names);
    d.force = l.vec3("force");
    d.distribution = static_cast<LoadDesc::Distribution>(l.choice("distribution", {"volume", "traction"}, 0));
    d.start = l.non_negative("start", "time in s", 0.0);
    d.ramp = l.non_negative("ramp", "duration in s", 0.0);
    l.done();
    s.loads.push_back(d);
  }

  std::set<std::string> probe_names;
  const json& probes = array_at(o, "probes", false);
  for (std::size_t i = 0; i < probes.size(); ++i) {
    Obj p(file, probes[i], index_path("probes", i));
    ProbeDesc d;
    d.json_path = p.path();
    d.name = read_column_name(p, probe_names, "probe");
    d.body = p.string("body");
    if (!body_names.count(d.body)) fail(file, p.at("body"), "expected the name of a body, found \"" + d.body + "\"");
    d.point = p.vec3("point");
    p.done();
    s.probes.push_back(d);
  }

  std::set<std::string> force_probe_names;
  const json& force_probes = array_at(o, "force_probes", false);
  for (std::size_t i = 0; i < force_probes.size(); ++i) {
    Obj p(file, force_probes[i], index_path("force_probes", i));
    ForceProbeDesc d;
    read_region(p, d, body_names);
    d.name = read_column_name(p, force_probe_names, "force probe");
    p.done();
    s.force_probes.push_back(d);
  }

  s.outputs = read_outputs(file, o.get("outputs"), s.simulation.haptic_rate);
  s.render = read_render(file, o.get("render"));
  s.instruments = read_instruments(file, o, s.directory, body_names);
  s.environment = read_environment(file, o, s.directory);
  s.contact = read_contact(file, o.get("contact"));
  s.haptics = read_haptics(file, o.get("haptics"), s.directory);
  if (const json* t = o.get("task")) s.task = read_task(file, *t, body_names);
  o.done();
  return s;
}

}  // namespace

Expected<SceneDesc> parse_scene(const std::string& text, const std::string& file) {
  try {
    return read_scene(text, file);
  } catch (const SceneFailure& f) {
    return f.error;
  }
}

Expected<SceneDesc> load_scene(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return bad_input(path, "", "no such file");
  if (std::filesystem::is_directory(path, ec)) return bad_input(path, "", "expected a scene file, found a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in) return bad_input(path, "", "cannot be opened for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return bad_input(path, "", "read failed");
  return parse_scene(text.str(), path);
}

// ---- score.json, read back for `lapsph report` (include/lapsph/app/instructor_report.h) ----------

Expected<ScoreFile> read_score_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return bad_input(path, "", "no such file; a report needs the folder of a run whose scene has a \"task\" section");
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) return bad_input(path, "", "cannot be read");
  json root;
  try {
    root = json::parse(text.str());
  } catch (const json::parse_error& e) {
    return bad_input(path, "", std::string("not valid JSON: ") + e.what());
  }
  ScoreFile f;
  f.path = path;
  auto text_at = [&](const char* key, std::string& into) -> Status {
    if (!root.is_object() || !root.contains(key) || !root[key].is_string()) return bad_input(path, key, "missing or not a string");
    into = root[key].get<std::string>();
    return Ok{};
  };
  auto number = [](const json& v) { return v.is_number() ? v.get<double>() : NAN; };
  std::string format;
  if (Status st = text_at("format", format); !st) return st.error();
  if (format != "lapsph-score") return bad_input(path, "format", "expected \"lapsph-score\", found \"" + format + "\"");
  for (auto [key, into] : {std::pair{"scene", &f.scene}, {"task", &f.task}, {"result", &f.result}, {"reason", &f.reason}, {"message", &f.message}})
    if (Status st = text_at(key, *into); !st) return st.error();
  if (root.contains("instrument") && root["instrument"].is_string()) f.instrument = root["instrument"].get<std::string>();
  if (root.contains("scope_instrument") && root["scope_instrument"].is_string()) f.scope_instrument = root["scope_instrument"].get<std::string>();
  if (!root.contains("decided_tick") || !root["decided_tick"].is_number_integer()) return bad_input(path, "decided_tick", "missing or not an integer");
  f.decided_tick = root["decided_tick"].get<std::int64_t>();
  if (root.contains("limits") && root["limits"].is_object())
    for (const auto& [k, v] : root["limits"].items()) f.limits.emplace_back(k, number(v));
  if (!root.contains("goals") || !root["goals"].is_array()) return bad_input(path, "goals", "missing or not an array");
  for (std::size_t k = 0; k < root["goals"].size(); ++k) {
    const json& g = root["goals"][k];
    const std::string at = "goals[" + std::to_string(k) + "]";
    if (!g.is_object() || !g.contains("name") || !g["name"].is_string() || !g.contains("met") || !g["met"].is_boolean())
      return bad_input(path, at, "expected an object with a name and met");
    GoalResult r{g["name"].get<std::string>(), g.value("type", std::string()), g["met"].get<bool>()};
    if (r.met && g.contains("tick") && g["tick"].is_number_integer()) r.tick = g["tick"].get<std::int64_t>();
    f.goals.push_back(r);
    f.goal_times.push_back(g.contains("time") ? number(g["time"]) : NAN);
    std::optional<Vec3> point;
    if (g.contains("point") && g["point"].is_array() && g["point"].size() == 3)
      point = Vec3(number(g["point"][0]), number(g["point"][1]), number(g["point"][2]));
    f.goal_points.push_back(point);
    f.goal_horizons.push_back(g.contains("horizon_deg") ? number(g["horizon_deg"]) : NAN);
  }
  if (!root.contains("metrics") || !root["metrics"].is_object()) return bad_input(path, "metrics", "missing or not an object");
  // nlohmann's object keeps its keys sorted; the metrics keep the order score.json wrote them in
  std::vector<std::pair<std::size_t, std::string>> order;
  const std::string& raw = text.str();
  const std::size_t metrics_at = raw.find("\"metrics\"");
  for (const auto& [k, v] : root["metrics"].items()) order.emplace_back(raw.find("\"" + k + "\"", metrics_at), k);
  std::sort(order.begin(), order.end());
  for (const auto& [pos, k] : order) f.metrics.emplace_back(k, number(root["metrics"][k]));
  return f;
}

}  // namespace lapsph
