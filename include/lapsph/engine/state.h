// State: exactly what a replay needs to continue a run, nothing else (after MuJoCo's mjData, less
// the scratch). Positions and velocities are per particle, in the Model's particle order.
#pragma once

#include <cstdint>
#include <vector>

#include "lapsph/engine/model.h"

namespace lapsph {

// One instrument at a tick boundary: where it is and what the device was last sent.
struct ToolState {
  ToolControls controls;                 // the controls the last tick ended with (the pose now)
  Vec3 contact_force = Vec3::Zero();     // N, the reaction on the instrument over the last tick, before the safety filter
  Vec3 haptic_force = Vec3::Zero();      // N, after it: what the device was sent
  double engaged = -1.0;                 // s in contact so far (the ramp-in), -1 while not touching
  double gain = 1.0;                     // output gain: 1, falling to 0 after a failed tick
  std::int32_t contacts = 0;             // organ particles it touched in the last tick
  std::int32_t rigid_contacts = 0;       // Bullet contact points with other instruments or the environment
  std::int32_t grasp_losses = 0;         // grasps that slipped (pulled past holding_force), this run
};

// An organ particle held between an instrument's jaws: it follows the instrument frame.
struct GraspedParticle {
  std::int32_t tool = 0;
  std::int32_t particle = 0;
  Vec3 local = Vec3::Zero();             // m, in the instrument frame
  // F of the particle when the jaws took hold, in the instrument frame (R^T F): the held tissue
  // moves rigidly with the jaws, so its deformation is this, turned with them (elasticity.cpp)
  Mat3 deformation = Mat3::Identity();
};

struct State {
  std::int64_t tick = 0;           // ticks completed; simulated time = tick * Model::tick_dt
  std::vector<Vec3> position;      // (n) x, m
  std::vector<Vec3> velocity;      // (n) v, m/s
  std::vector<ToolState> tools;    // (instruments)
  std::vector<GraspedParticle> grasped;  // in the order they were grasped
  // Split integrator only (else empty): the organ particles an instrument pushed in the last
  // substep, in increasing order, and the instrument surface's normal there. Its pressure solve
  // holds them along the normal, as the instrument does: free, they would relieve the pressure
  // that the instrument feels.
  std::vector<std::int32_t> tool_contact;
  std::vector<Vec3> tool_contact_normal;
  // Split integrator only (empty: zeros): per particle, the pressure its last solve added to the
  // one the state implied (sigma - sigma0, Pa). The next solve starts from sigma0 plus it: the
  // pressure changes smoothly from one substep to the next, so it starts closer (README Physics
  // notes 7). It sets where the iterations start, so a resumed run needs it.
  std::vector<double> pressure_increment;
};

// The rest state: x = X, v = each body's initial velocity (zero for clamped particles).
State initial_state(const Model& model);

// Stable 64-bit hash: FNV-1a over tick, then every position and velocity component as the
// IEEE-754 bytes of a double, in particle order, then the instruments, the grasped particles and
// (when there are any) the particles in instrument contact and the pressure increments. Equal states give equal hashes on any run of the
// same build; this is what determinism tests and replay checks compare.
std::uint64_t state_hash(const State& state);

// Simulated time of a state, s.
inline double state_time(const Model& model, const State& state) {
  return static_cast<double>(state.tick) * model.tick_dt;
}

}  // namespace lapsph
