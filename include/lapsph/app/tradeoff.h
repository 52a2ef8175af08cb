// `lapsph tradeoff`: the speed-accuracy trade measured. A sweep is a list of cases (a reference
// problem x resolution x integrator x CFL); each case runs alone (so a job array can spread a sweep),
// writes its rows to case_NNNN.csv, and the merge collects them into tradeoff.csv and tradeoff.png.
//
// Problems and their references (README, "Speed and accuracy"):
//   cantilever         small-deflection tip load: tip deflection against P L^3 / (3 E I)
//   elastica           large-deflection tip load, alpha = P L^2 / (E I) = 5: tip y/L against 0.7138
//   bending_frequency  first bending frequency against Euler-Bernoulli, 1.8751^2/(2 pi L^2) sqrt(EI/(rho A));
//                      the note gives the numerical damping (log decrement per period, undamped run)
//   default_probes     the default scene's probes: largest displacement difference over the run, as a
//                      fraction of the largest displacement, against the sweep's fine explicit case
//   default_grasper    the default scene's grasper: peak contact force against the same case's
// Rows of the default scene's problems get their error in the merge, from the reference case's
// case_NNNN_probes.csv.
#pragma once

#include <string>
#include <vector>

#include "lapsph/app/loop.h"
#include "lapsph/engine/error.h"

namespace lapsph {

struct TradeoffCase {
  std::string problem;       // "cantilever", "elastica", "bending_frequency", "default" (probes and grasper)
  int across = 0;            // particles across the beam's thickness; 0: the scene's own
  std::string integrator;    // simulation.integrator
  double cfl = 0.3;
  bool reference = false;    // the fine explicit case the default scene's rows are measured against
  bool accurate = false;     // the beams in the accurate mode: the quadratic correction with the
                             // second-order quadrature (README Physics notes 9 and 11)
};

// "ci": a small sweep for the test run (about a minute); "full": the sweep behind the README table.
Expected<std::vector<TradeoffCase>> tradeoff_sweep(const std::string& name);

struct TradeoffRow {
  int index = 0;              // the case
  std::string problem, metric, integrator;
  std::string mode = "default";  // "default" or "accurate" (TradeoffCase::accurate)
  double cfl = 0.0;
  int across = 0;
  int particles = 0;
  bool reference = false;
  double simulated_seconds = 0.0, wall_seconds = 0.0;
  double cost = 0.0;          // wall seconds per simulated second (1 is real time)
  double substeps_per_tick = 0.0;
  double value = 0.0, expected = 0.0;
  double error = 0.0;         // |value - expected| / |expected| (NaN until the merge sets it)
  double vs_explicit = 0.0;   // the merge: |value - v| / |v| for v the explicit integrator's value at the
                              // same problem, resolution and mode at its smallest CFL (NaN when none)
  std::string note;
};

struct TradeoffOptions {
  std::string sweep = "ci";
  std::string scene = "assets/scenes/default.json";  // the default scene's problems
  std::string out = "out/tradeoff";
  int threads = 0;            // 0: the number of cores
  double default_duration = 0.0;  // s of the default scene per case (0: the sweep's own)
};

// Runs case `index` of the sweep and writes out/case_NNNN.csv (and case_NNNN_probes.csv).
Expected<std::vector<TradeoffRow>> run_tradeoff_case(const TradeoffOptions& options, int index);

// Reads case_NNNN.csv files (the folders' and the files given), fills in the errors that need a
// reference case, writes out/tradeoff.csv and out/tradeoff.png, and returns the rows by case.
Expected<std::vector<TradeoffRow>> merge_tradeoff(const std::vector<std::string>& inputs, const std::string& out);

// The beams of README Physics notes 5 (also tests/test_cantilever.cpp's): L = 0.1 m, a 1 cm square
// section, E = 1 MPa, nu = 0, rho = 1000 kg/m^3, at 200 ticks per second without gravity; clamped
// over 3 layers behind x = 0 (a full kernel support), the load -z over the last layer.
struct BeamCase {
  int across = 4;                 // particles across the thickness
  double load = 0.0;              // N, the tip load
  double damping = 0.0;           // 1/s, elasticity.damping
  double duration = 0.5, ramp = 0.0;  // s
  std::string integrator = "velocity_verlet";
  double cfl = 0.3;
  std::string elasticity;         // more elasticity keys, as ", \"key\": value, ..."
};
std::string beam_scene(const BeamCase& beam);

// Mean displacement of a beam's tip layer (the particles at the largest x), every tick.
class BeamTipRecorder final : public RunObserver {
 public:
  explicit BeamTipRecorder(const Model& model);
  Status on_tick(const BuiltScene& scene, const State& state, const TickFindings&) override;
  std::vector<Vec3> history;  // m

 private:
  std::vector<int> tip_;
};

std::string tradeoff_csv_header();
std::string tradeoff_csv_row(const TradeoffRow& row);

}  // namespace lapsph
