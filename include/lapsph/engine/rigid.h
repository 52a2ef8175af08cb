// Rigid contact through Bullet (src/engine/rigid_world.cpp is its only user): instruments as compounds of
// convex hulls (one per part, jaws posed), the environment as static triangle meshes. Instruments
// are kinematic, so a contact is answered only in the haptic force: a wall of the scene's stiffness.
#pragma once

#include <memory>
#include <vector>

#include "lapsph/engine/model.h"

namespace lapsph {

struct RigidContacts {
  std::vector<Vec3> force;            // (instruments) N, summed penalty forces
  std::vector<std::int32_t> points;   // (instruments) contact points
};

class RigidWorld {
 public:
  // Null when the scene has no instrument.
  static std::shared_ptr<RigidWorld> create(const Model& model);
  ~RigidWorld();
  RigidWorld(const RigidWorld&) = delete;
  RigidWorld& operator=(const RigidWorld&) = delete;

  // Places the instruments at `poses` and finds their contacts with each other and with the
  // environment. Each pair pushes apart with the stiffness times its deepest penetration now;
  // nothing is cached between calls, so the result depends on the poses alone (a resumed run
  // repeats it). Contacts within 15 mm of an instrument's trocar (where it passes the wall) are
  // not counted.
  void collide(const Model& model, const std::vector<ToolPose>& poses, RigidContacts& out);

  struct Impl;

 private:
  explicit RigidWorld(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace lapsph
