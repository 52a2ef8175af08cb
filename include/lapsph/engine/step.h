// One tick of the fixed-rate loop (src/engine/step.cpp): the order of the stages is written there once.
#pragma once

#include "lapsph/engine/controls.h"
#include "lapsph/engine/scratch.h"
#include "lapsph/engine/state.h"
#include "lapsph/engine/threads.h"

namespace lapsph {

class RigidWorld;  // include/lapsph/engine/rigid.h

// Advances `state` by one tick (Model::tick_dt) in at least Model::min_substeps_per_tick physics
// substeps. `rigid` is the Bullet world of the model's instruments and environment
// (RigidWorld::create(model)); it may be null only for a model without instruments.
// (model, controls, state) => (state, scratch)
void step_tick(const Model& model, const Controls& controls, State& state, Scratch& scratch,
               ThreadPool& pool, RigidWorld* rigid);

// Settling before tick 0 (src/engine/settle.cpp): Model::settle_ticks ticks with whole gravity, the
// instruments held at `pose` (one per instrument: where the run's driver starts them, a
// recording's first row) or else at the keyframes' pose at time 0, and mass damping
// Model::settle_damping, then the clock back at tick 0 and the velocities as they were. Nothing
// when settle_ticks is 0. False, with the failure (its message names simulation.settle), when the
// settling blew up.
// (model, state) => (state)
bool settle(const Model& model, State& state, ThreadPool& pool, TickFailure& failure, const std::vector<ToolControls>* pose = nullptr);

// Stage functions, one file each; each comment says what it reads and what it writes.

// (model, controls, state.velocity) => (scratch.force, scratch.probe_external): gravity, distributed
// loads, damping -c m v; and what of it each force probe's particle received.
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
// (model.held, scratch.force, scratch.volume.solved_force) => (scratch.reaction): what each fixed region
// does to hold its particles, R = -sum of the force on them along their held axes (m a = f + R with
// a = 0), from the last substep's force (and the split integrator's pressure force)
void support_reactions(const Model& model, Scratch& scratch);
// (model.force_probe_*, scratch.force, scratch.probe_external, scratch.volume.solved_force) => (scratch.probe_force):
// the tissue's internal force on each force probe's particles (elastic stress, hourglass control,
// the split integrator's pressure) at the last substep: the force the rest of the body exerts on
// the region across its boundary (src/engine/force_probes.cpp)
void force_probe_forces(const Model& model, Scratch& scratch);

// Contact (src/engine/contact_grid.cpp, contact.cpp). The grid: (state.position) => (grid).
void build_grid(const Model& model, const State& state, SpatialGrid& grid);
// Zeroes the tick's impulse sums. (model) => (scratch.contact)
void begin_contact_tick(const Model& model, Scratch& scratch);
// One substep's contacts, the instruments moving from fraction f0 to f1 of the tick over dt.
// (model, controls, state) => (state.position, state.velocity, scratch.contact)
void resolve_contacts(const Model& model, const Controls& controls, double f0, double f1, double dt, State& state,
                      Scratch& scratch, ThreadPool& pool);
// Grasping (src/engine/grasp.cpp). Each substep, grasped particles follow their instrument's frame
// from fraction f0 to f1 of the tick; the impulse that moves them is the instrument's.
// (model, controls, state.grasped) => (state.position, state.velocity, scratch.contact.tool_impulse,
// grasp_impulse and grasp_rotation)
void follow_grasps(const Model& model, const Controls& controls, State& state, double f0, double f1, double dt,
                   ContactScratch& scratch);
// After a tick: jaws that closed past grasp_below hold the tissue between them; jaws that opened
// let it go, and so do jaws that held it with more than holding_force over the tick (a slip).
// (model, controls, scratch.contact) => (state.grasped, state.tools[].grasp_losses)
void update_grasps(const Model& model, const Controls& controls, State& state, Scratch& scratch);
// The instrument frames' rotations at the state's controls (a tick's start), for the held
// tissue's deformation in the force pass before the first substep moves them.
// (model, state.tools) => (scratch.grasp_rotation)
void set_grasp_rotations(const Model& model, const State& state, ContactScratch& scratch);
// The farthest any instrument particle moves over the tick, m (bounds the substep: no tunnelling).
double tool_travel(const Model& model, const Controls& controls, const State& state);

// Stage: haptics, at the end of a tick (src/engine/haptics.cpp): the reaction on each instrument,
// minus the impulses it gave the organs over the tick plus Bullet's wall force (the environment's
// stiffness times the depth). The device's safety filter is the application's
// (include/lapsph/app/haptics.h). (scratch.contact impulses, rigid contacts) => (state.tools)
void update_tool_forces(const Model& model, RigidWorld* rigid, State& state, Scratch& scratch);

}  // namespace lapsph
