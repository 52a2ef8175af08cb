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

  ~Impl() {
    for (auto& o : objects) world.removeCollisionObject(o.get());
  }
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
    impl->world.addCollisionObject(object.get(), btBroadphaseProxy::KinematicFilter, btBroadphaseProxy::AllFilter);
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
    impl->world.addCollisionObject(object.get(), btBroadphaseProxy::StaticFilter,
                                   btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter);
    impl->meshes.push_back(std::move(mesh));
    impl->shapes.push_back(std::move(shape));
    impl->objects.push_back(std::move(object));
  }
  return std::shared_ptr<RigidWorld>(new RigidWorld(std::move(impl)));
}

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
  w.world.performDiscreteCollisionDetection();
  const double k = model.contact.environment_stiffness;
  auto tool_index = [&](const btCollisionObject* o) -> int {
    for (std::size_t t = 0; t < tools; ++t)
      if (w.tool_object[t] == o) return static_cast<int>(t);
    return -1;
  };
  for (int m = 0; m < w.dispatcher.getNumManifolds(); ++m) {
    const btPersistentManifold* manifold = w.dispatcher.getManifoldByIndexInternal(m);
    const int a = tool_index(manifold->getBody0()), b = tool_index(manifold->getBody1());
    for (int c = 0; c < manifold->getNumContacts(); ++c) {
      const btManifoldPoint& p = manifold->getContactPoint(c);
      const double depth = -p.getDistance();
      if (depth <= 0.0) continue;
      const Vec3 normal_on_b = eig(p.m_normalWorldOnB);  // points from B towards A
      const Vec3 at = eig(p.getPositionWorldOnA());
      for (const auto& [t, sign] : {std::pair{a, 1.0}, std::pair{b, -1.0}}) {
        if (t < 0) continue;
        if ((at - model.instruments[static_cast<std::size_t>(t)].trocar).norm() < kTrocarClearance) continue;
        out.force[static_cast<std::size_t>(t)] += sign * k * depth * normal_on_b;
        ++out.points[static_cast<std::size_t>(t)];
      }
    }
  }
}

}  // namespace lapsph
