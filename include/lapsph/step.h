// One tick of the fixed-rate loop (src/step.cpp): the order of the stages is written there once.
#pragma once

#include "lapsph/controls.h"
#include "lapsph/scratch.h"
#include "lapsph/state.h"
#include "lapsph/threads.h"

namespace lapsph {

// Advances `state` by one tick (Model::tick_dt) in Model::substeps_per_tick physics substeps.
// (model, controls, state) => (state, scratch)
void step_tick(const Model& model, const Controls& controls, State& state, Scratch& scratch,
               ThreadPool& pool);

// Stage functions, one file each; each comment says what it reads and what it writes.

// (model, controls, state.velocity) => (scratch.force): gravity, distributed loads, damping -c m v.
void accumulate_external_forces(const Model& model, const Controls& controls, const State& state,
                                Scratch& scratch, ThreadPool& pool);

// Integrator parts. Velocity Verlet: kick(dt/2), drift(dt), forces, kick(dt/2).
// Symplectic Euler: kick(dt), drift(dt). RK2 (midpoint): half steps to the midpoint, forces there,
// then full steps from the start. Clamped particles (inverse mass 0) do not move.
// (scratch.force) => (state.velocity)
void kick(const Model& model, const Scratch& scratch, double dt, State& state, ThreadPool& pool);
// (state.velocity) => (state.position), through XSPH smoothing when the scene sets elasticity.xsph
void drift(const Model& model, double dt, State& state, Scratch& scratch, ThreadPool& pool);

// (model.clamped) => (state.position, state.velocity): clamped particles held at rest.
void apply_constraints(const Model& model, State& state, ThreadPool& pool);

// Contact (src/contact_grid.cpp, src/contact.cpp). The grid: (state.position) => (grid).
void build_grid(const Model& model, const State& state, UniformGrid& grid);
// Zeroes the tick's impulse sums. (model) => (scratch.contact)
void begin_contact_tick(const Model& model, Scratch& scratch);
// One substep's contacts, the instruments moving from fraction f0 to f1 of the tick over dt.
// (model, controls, state) => (state.position, state.velocity, scratch.contact)
void resolve_contacts(const Model& model, const Controls& controls, double f0, double f1, double dt, State& state,
                      Scratch& scratch);
// After a tick: jaws that closed past grasp_below hold the tissue between them; jaws that opened
// let it go. (model, controls, scratch.contact) => (state.grasped)
void update_grasps(const Model& model, const Controls& controls, State& state, Scratch& scratch);
// The farthest any instrument particle moves over the tick, m (bounds the substep: no tunnelling).
double tool_travel(const Model& model, const Controls& controls, const State& state);

}  // namespace lapsph
