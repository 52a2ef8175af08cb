// Bullet collision world for the instruments and the static environment (see include/lapsph/engine/rigid.h).
#include <btBulletCollisionCommon.h>

#include "lapsph/engine/rigid.h"

namespace lapsph {
namespace {

constexpr double kMargin = 2e-4;         // m, Bullet's collision margin (its default, 4 cm, is far too large here)
constexpr double kTrocarClearance = 0.015;  // m

btVector3 bt(const Vec3& v) { return {static_cast<btScalar>(v.x()), static_cast<btScalar>(v.y()), static_cast<btScalar>(v.z())}; }
Vec3 eig(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

btTransform transform(const Mat3& r, const Vec3& t) {
  btMatrix3x3 b(static_cast<btScalar>(r(0, 0)), static_cast<btScalar>(r(0, 1)), static_cast<btScalar>(r(0, 2)),
                static_cast<btScalar>(r(1, 0)), static_cast<btScalar>(r(1, 1)), static_cast<btScalar>(r(1, 2)),
                static_cast<btScalar>(r(2, 0)), static_cast<btScalar>(r(2, 1)), static_cast<btScalar>(r(2, 2)));
  return btTransform(b, bt(t));
}

}  // namespace

struct RigidWorld::Impl {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btCollisionWorld world{&dispatcher, &broadphase, &config};
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btTriangleMesh>> meshes;
  std::vector<std::unique_ptr<btCollisionObject>> objects;
  std::vector<btCompoundShape*> tool_shape;         // (instruments)
  std::vector<btCollisionObject*> tool_object;      // (instruments)
  std::vector<btCollisionObject*> environment_object;  // (environment meshes)
};

RigidWorld::RigidWorld(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RigidWorld::~RigidWorld() = default;

std::shared_ptr<RigidWorld> RigidWorld::create(const Model& model) {
  if (model.instruments.empty()) return nullptr;
  auto impl = std::make_unique<Impl>();
  for (const InstrumentModel& tool : model.instruments) {
    auto compound = std::make_unique<btCompoundShape>();
    for (const InstrumentPartModel& part : tool.parts) {
      std::unique_ptr<btCollisionShape> child;
      if (part.sphere) {
        child = std::make_unique<btSphereShape>(static_cast<btScalar>(part.radius));
        compound->addChildShape(btTransform(btMatrix3x3::getIdentity(), bt(part.center)), child.get());
      } else {
        auto hull = std::make_unique<btConvexHullShape>();
        for (const Vec3& v : part.mesh.vertices) hull->addPoint(bt(v), false);
        hull->recalcLocalAabb();
        hull->setMargin(static_cast<btScalar>(kMargin));
        child = std::move(hull);
        compound->addChildShape(btTransform::getIdentity(), child.get());
      }
      impl->shapes.push_back(std::move(child));
    }
    auto object = std::make_unique<btCollisionObject>();
    object->setCollisionShape(compound.get());
    object->setCollisionFlags(object->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
    impl->tool_shape.push_back(compound.get());
    impl->tool_object.push_back(object.get());
    impl->shapes.push_back(std::move(compound));
    impl->objects.push_back(std::move(object));
  }
  for (const EnvironmentModel& env : model.environment) {
    auto mesh = std::make_unique<btTriangleMesh>();
    for (const auto& t : env.mesh.triangles)
      mesh->addTriangle(bt(env.mesh.vertices[t[0]]), bt(env.mesh.vertices[t[1]]), bt(env.mesh.vertices[t[2]]));
    auto shape = std::make_unique<btBvhTriangleMeshShape>(mesh.get(), true);
    shape->setMargin(static_cast<btScalar>(kMargin));
    auto object = std::make_unique<btCollisionObject>();
    object->setCollisionShape(shape.get());
    object->setCollisionFlags(object->getCollisionFlags() | btCollisionObject::CF_STATIC_OBJECT);
    impl->environment_object.push_back(object.get());
    impl->meshes.push_back(std::move(mesh));
    impl->shapes.push_back(std::move(shape));
    impl->objects.push_back(std::move(object));
  }
  return std::shared_ptr<RigidWorld>(new RigidWorld(std::move(impl)));
}

namespace {

// The deepest penetration that one contactPairTest reports between an instrument and another
// object, and how many points penetrate. Points within an instrument's trocar clearance (where its
// shaft passes the abdominal wall) do not count. Bullet gives each point's normal on its second
// object, pointing towards the first.
struct DeepestPoint final : btCollisionWorld::ContactResultCallback {
  DeepestPoint(const btCollisionObject* tool, const Vec3& trocar, const Vec3* other_trocar)
      : tool_(tool), trocar_(trocar), other_trocar_(other_trocar) {}
  btScalar addSingleResult(btManifoldPoint& p, const btCollisionObjectWrapper* a, int, int,
                           const btCollisionObjectWrapper*, int, int) override {
    const double d = -p.getDistance();
    if (d <= 0.0) return 0;
    const bool tool_is_a = a->getCollisionObject() == tool_;
    const Vec3 on_tool = eig(tool_is_a ? p.getPositionWorldOnA() : p.getPositionWorldOnB());
    const Vec3 on_other = eig(tool_is_a ? p.getPositionWorldOnB() : p.getPositionWorldOnA());
    if ((on_tool - trocar_).norm() < kTrocarClearance) return 0;
    if (other_trocar_ && (on_other - *other_trocar_).norm() < kTrocarClearance) return 0;
    ++points;
    if (d > depth) depth = d, normal = (tool_is_a ? 1.0 : -1.0) * eig(p.m_normalWorldOnB);  // out of the other object
    return 0;
  }
  int points = 0;
  double depth = 0.0;
  Vec3 normal = Vec3::Zero();

 private:
  const btCollisionObject* tool_;
  Vec3 trocar_;
  const Vec3* other_trocar_;
};

}  // namespace

// Every pair is queried afresh (contactPairTest builds and frees its own collision algorithm), in
// a fixed order: nothing is cached between calls, so the forces are a function of the poses alone
// and a run resumed from a saved State repeats them bit for bit. Each pair pushes the instrument
// out of the other object with the stiffness times its deepest current penetration.
void RigidWorld::collide(const Model& model, const std::vector<ToolPose>& poses, RigidContacts& out) {
  Impl& w = *impl_;
  const std::size_t tools = model.instruments.size();
  out.force.assign(tools, Vec3::Zero());
  out.points.assign(tools, 0);
  for (std::size_t t = 0; t < tools; ++t) {
    const InstrumentModel& tool = model.instruments[t];
    for (std::size_t p = 0; p < tool.parts.size(); ++p)
      if (tool.parts[p].jaw != JawSide::kFixed)
        w.tool_shape[t]->updateChildTransform(static_cast<int>(p), transform(part_rotation(tool, static_cast<int>(p), poses[t].jaw), Vec3::Zero()), false);
    w.tool_shape[t]->recalculateLocalAabb();
    w.tool_object[t]->setWorldTransform(transform(poses[t].rotation, poses[t].origin));
  }
  const double k = model.contact.environment_stiffness;
  // the force on instrument t out of `other`, and the points counted for both
  auto push_out = [&](std::size_t t, btCollisionObject* other, const Vec3* other_trocar, std::int32_t* other_points) {
    DeepestPoint deepest(w.tool_object[t], model.instruments[t].trocar, other_trocar);
    w.world.contactPairTest(w.tool_object[t], other, deepest);
    out.points[t] += deepest.points;
    if (other_points) *other_points += deepest.points;
    return Vec3(k * deepest.depth * deepest.normal);
  };
  for (std::size_t t = 0; t < tools; ++t) {
    for (btCollisionObject* env : w.environment_object) out.force[t] += push_out(t, env, nullptr, nullptr);
    for (std::size_t u = t + 1; u < tools; ++u) {  // instrument against instrument: equal and opposite
      const Vec3 f = push_out(t, w.tool_object[u], &model.instruments[u].trocar, &out.points[u]);
      out.force[t] += f;
      out.force[u] -= f;
    }
  }
}

}  // namespace lapsph
