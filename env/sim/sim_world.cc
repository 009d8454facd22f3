#include "env/sim/sim_world.h"

#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "env/core/check.h"
#include "env/core/rng.h"
#include "env/core/scene.h"
#include "env/core/state_hash.h"

namespace cleanarena::sim {
namespace {

constexpr uint64_t kDebrisStream = 11;  // DeriveSeed streams of a world's generators
constexpr uint64_t kMotionStream = 12;
constexpr uint64_t kPileStream = 13;
constexpr double kTableThickness = 0.04;  // m: the table's box, its top face T's xy plane
constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kMaxToolSpeed = 2.0;   // m/s, ToolPath validation
constexpr double kReachTolerance = 1e-3;  // m: a waypoint the IK misses by more is unreachable
constexpr double kAxisTolerance = 1e-2;   // rad: likewise for the tool's axis

// collision groups
constexpr int kGroupTable = 1 << 6;
constexpr int kGroupDebris = 1 << 7;
constexpr int kGroupArm = 1 << 8;

btVector3 Bt(const Eigen::Vector3d& v) { return btVector3(btScalar(v.x()), btScalar(v.y()), btScalar(v.z())); }
Eigen::Vector3d Eig(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

btTransform Bt(const Eigen::Isometry3d& X) {
  const Eigen::Quaterniond q(X.linear());
  return btTransform(btQuaternion(btScalar(q.x()), btScalar(q.y()), btScalar(q.z()), btScalar(q.w())),
                     Bt(Eigen::Vector3d(X.translation())));
}

Eigen::Isometry3d Eig(const btTransform& t) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  const btQuaternion q = t.getRotation();
  X.linear() = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).toRotationMatrix();
  X.translation() = Eig(t.getOrigin());
  return X;
}

Eigen::Isometry3d PlanarPose(double x, double y, double z, double yaw_rad) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(x, y, z);
  X.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return X;
}

void SetMaterial(btCollisionObject& body, const v1::Material& m) {
  body.setFriction(btScalar(m.friction()));
  body.setRollingFriction(btScalar(m.rolling_friction()));
  body.setSpinningFriction(btScalar(m.spinning_friction()));
  body.setRestitution(btScalar(m.restitution()));
}

// A link's centre-of-mass frame K in its link frame L: at the COM, along the principal axes.
struct ComFrame {
  Eigen::Isometry3d X_LK = Eigen::Isometry3d::Identity();
  Eigen::Vector3d principal_inertia = Eigen::Vector3d::Zero();
};

ComFrame MakeComFrame(const ArmLink& link) {
  ComFrame f;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(link.inertia_Com_L);
  Eigen::Matrix3d R = eig.eigenvectors();
  if (R.determinant() < 0) R.col(2) = -R.col(2);
  f.X_LK.linear() = R;
  f.X_LK.translation() = link.p_LCom_L;
  f.principal_inertia = eig.eigenvalues().cwiseMax(1e-6);
  return f;
}

}  // namespace

struct SimWorld::Impl {
  core::Scenario scenario;
  core::CellGrid grid;
  ArmModel arm;
  Eigen::Isometry3d X_BT, X_BR;
  std::vector<ComFrame> com;  // per arm link (0 = base)
  Eigen::VectorXd q_seed;     // elbow-up guess for the IK

  // Bullet, rebuilt at every Reset so that a seed replays bit for bit
  std::unique_ptr<btDefaultCollisionConfiguration> config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btAxisSweep3> broadphase;
  std::unique_ptr<btMultiBodyConstraintSolver> solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> world;
  // the table's shape: its box, or (a pile) a compound of the box and the pile's bumps, made
  // once (fixed to the table, the same every episode) and kept across Resets
  std::unique_ptr<btBoxShape> table_box;
  std::unique_ptr<btSphereShape> bump_shape;
  std::unique_ptr<btCompoundShape> table_compound;
  std::unique_ptr<btRigidBody> table;
  std::vector<std::unique_ptr<btCollisionShape>> kind_shapes;  // per debris kind
  std::vector<btVector3> kind_inertia;
  struct Body {
    std::unique_ptr<btRigidBody> body;  // its user index: its place in `debris`
    int kind = 0;
    DebrisStatus status = DebrisStatus::kOnTable;
    btTransform last;
  };
  std::vector<Body> debris;
  std::unique_ptr<btMultiBody> mb;
  std::vector<std::unique_ptr<btCompoundShape>> link_shapes;
  std::vector<std::unique_ptr<btCollisionShape>> primitive_shapes;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders;
  std::vector<std::unique_ptr<btMultiBodyJointMotor>> motors;
  std::vector<std::unique_ptr<btMultiBodyJointLimitConstraint>> limits;

  core::Rng motion_rng;
  Eigen::VectorXd q_cmd;     // commanded joint positions
  Eigen::Vector3d p_cmd_B;   // commanded tool position
  Eigen::Vector3d z_cmd_B;   // commanded tool axis
  double dt = 1.0 / 240.0;
  int64_t steps = 0;
  int64_t arm_table_contacts = 0;
  double max_limit_violation = 0.0;
  double bullet_wall_s = 0.0;
  std::vector<double> kind_adhesion_n;  // per debris kind: the body's adhesion plus the table's
  bool adhesive = false;                // any of them > 0
  std::vector<double> kind_friction;    // per debris kind: the pair's friction with the table
  std::vector<uint8_t> touching;        // per debris body: touching the table (FindTouching)

  explicit Impl(const core::Scenario& s);
  ~Impl() { Teardown(); }
  void Teardown();
  void Build(uint64_t seed);
  void BuildTableShape();
  void BuildArm();
  void SetArm(const Eigen::VectorXd& q);
  Eigen::Isometry3d ToolPoseB() const;
  void Tick(bool vacuum_on);
  // no debris body awake (Execute's free-space segments need every body at rest)
  bool AllDebrisAtRest() const;
  // a tick of free space: the arm set to q (at rest there), the world not stepped, the clock on
  void MoveArmFreely(const Eigen::VectorXd& q);
  // max_limit_violation updated with the arm's joint positions now
  void TrackJointLimits();
  void ApplyVacuum();
  void FindTouching();
  void UpdateDebrisStatus();
  void SleepSlowDebris();
  ArmModel::IkResult SolveB(const Eigen::Vector3d& p_B, const Eigen::Vector3d& z_B,
                            const Eigen::VectorXd& q0, int iterations, double tol) const {
    const Eigen::Isometry3d X_RB = X_BR.inverse();
    return arm.SolveTool(X_RB * p_B, X_RB.linear() * z_B, q0, iterations, tol);
  }
};

SimWorld::Impl::Impl(const core::Scenario& s)
    : scenario((core::ValidateScenario(s), s)),
      grid(core::MakeCellGrid(s)),
      arm(ArmModel::FromUrdf(core::ReadDataFile(s.arm().urdf(), "arm.urdf"), s.arm().urdf(), s.arm().tool_link())) {
  const auto& t = s.table();
  X_BT = PlanarPose(t.pose().x_m(), t.pose().y_m(), t.height_m(), t.pose().yaw_deg() * kDegToRad);
  const auto& a = s.arm();
  X_BR = PlanarPose(a.base_x_m(), a.base_y_m(), a.base_z_m(), a.base_yaw_deg() * kDegToRad);
  dt = s.physics().time_step_s();
  for (const ArmLink& link : arm.links()) com.push_back(MakeComFrame(link));
  // an elbow-up guess: shoulder raised, elbow and wrist bent so that the tool points down
  q_seed = Eigen::VectorXd::Zero(arm.num_joints());
  const double guess[] = {0.0, -0.4, 1.2, -0.8};
  for (int i = 0; i < std::min(4, arm.num_joints()); ++i) q_seed[i] = guess[i];

  // the table must be within reach: every cell centre at working and approach height
  const Eigen::Vector3d z_down = -X_BT.linear().col(2);
  for (int cell = 0; cell < grid.num_cells(); ++cell) {
    const core::Vec2 c = grid.Centre(cell);
    for (double h : {s.vacuum().working_height_m(), s.arm().approach_height_m()}) {
      const Eigen::Vector3d p = X_BT * Eigen::Vector3d(c.x, c.y, h);
      Eigen::VectorXd q0 = q_seed;
      q0[0] = std::atan2((X_BR.inverse() * p).y(), (X_BR.inverse() * p).x());
      const ArmModel::IkResult ik = SolveB(p, z_down, q0, 300, 1e-5);
      if (ik.position_error_m > kReachTolerance || ik.axis_error_rad > 1e-2) {
        std::ostringstream m;
        m << "table.pose = (" << t.pose().x_m() << ", " << t.pose().y_m() << ", yaw "
          << t.pose().yaw_deg() << " deg), table.height_m = " << t.height_m()
          << ": the table is out of the arm's reach (cell " << cell << " at " << h * 1000
          << " mm above the table is missed by " << ik.position_error_m * 1000 << " mm)";
        throw std::invalid_argument(m.str());
      }
    }
  }
}

void SimWorld::Impl::Teardown() {
  if (world) {
    for (auto& m : motors) world->removeMultiBodyConstraint(m.get());
    for (auto& l : limits) world->removeMultiBodyConstraint(l.get());
    for (auto& c : colliders) world->removeCollisionObject(c.get());
    if (mb) world->removeMultiBody(mb.get());
    for (auto& d : debris) {
      if (d.status == DebrisStatus::kOnTable) world->removeRigidBody(d.body.get());
    }
    if (table) world->removeRigidBody(table.get());
  }
  motors.clear();
  limits.clear();
  colliders.clear();
  mb.reset();
  link_shapes.clear();
  primitive_shapes.clear();
  debris.clear();
  kind_shapes.clear();
  kind_inertia.clear();
  table.reset();
  world.reset();
  solver.reset();
  broadphase.reset();
  dispatcher.reset();
  config.reset();
}

void SimWorld::Impl::Build(uint64_t seed) {
  Teardown();
  // Bullet inflates every AABB by this much and unites overlapping bodies into one simulation
  // island: its 2 cm default chains millimetre debris all over the table into one island that
  // wakes whenever the arm comes near any of it. It is a process-wide Bullet setting; 2 mm
  // suits the scale of everything this library simulates. Written once, before the first world
  // steps: worlds of other sessions read it while they simulate.
  static std::once_flag threshold_once;
  std::call_once(threshold_once, [] { gContactBreakingThreshold = btScalar(0.002); });
  config = std::make_unique<btDefaultCollisionConfiguration>();
  dispatcher = std::make_unique<btCollisionDispatcher>(config.get());
  // tight world bounds around arm and table: the default broadphase's 5 cm inflation would
  // pair every millimetre-sized body with its neighbours (docs/platform.md)
  const Eigen::Vector3d t = X_BT.translation(), r = X_BR.translation();
  const Eigen::Vector3d lo = t.cwiseMin(r) - Eigen::Vector3d(1.5, 1.5, 1.5);
  const Eigen::Vector3d hi = t.cwiseMax(r) + Eigen::Vector3d(1.5, 1.5, 1.5);
  // one handle per body: the debris (at most core::kMaxDebris), the arm's links, the table
  int bodies = 0;
  for (const auto& cluster : scenario.debris()) bodies += cluster.count();
  const int handles = bodies + static_cast<int>(arm.links().size()) + 64;
  CLEANARENA_CHECK(handles < 32767);  // btAxisSweep3's 16-bit handles; ValidateScenario keeps it
  broadphase = std::make_unique<btAxisSweep3>(Bt(lo), Bt(hi), static_cast<unsigned short>(handles));
  solver = std::make_unique<btMultiBodyConstraintSolver>();
  world = std::make_unique<btMultiBodyDynamicsWorld>(dispatcher.get(), broadphase.get(),
                                                     solver.get(), config.get());
  world->setGravity(btVector3(0, 0, btScalar(-9.81)));
  world->setForceUpdateAllAabbs(false);  // sleeping debris keeps its AABB: no work per step

  // table: a static box whose top face is T's xy plane, with its pile's bumps if it has one
  const auto& ts = scenario.table();
  if (!table_box) BuildTableShape();
  Eigen::Isometry3d X_BTable = X_BT;
  X_BTable.translation() += X_BT.linear() * Eigen::Vector3d(0, 0, -kTableThickness / 2);
  btCollisionShape* const table_shape = table_compound ? static_cast<btCollisionShape*>(table_compound.get()) : table_box.get();
  table = std::make_unique<btRigidBody>(0.0, nullptr, table_shape);
  table->setWorldTransform(Bt(X_BTable));
  SetMaterial(*table, ts.material());
  world->addRigidBody(table.get(), kGroupTable, kGroupDebris | kGroupArm);

  // debris kinds: one shared shape each
  for (const auto& kind : scenario.debris_kinds()) {
    const double margin = 0.0003;
    const Eigen::Vector3d half(kind.size_x_m() / 2, kind.size_y_m() / 2, kind.size_z_m() / 2);
    std::unique_ptr<btCollisionShape> shape;
    if (kind.shape() == v1::BOX) {
      shape = std::make_unique<btBoxShape>(Bt(half));
    } else if (kind.shape() == v1::SPHERE) {
      shape = std::make_unique<btSphereShape>(btScalar(half.x()));
    } else {  // ellipsoid (a bean): a capsule along x, cheap and exact in collision tests
      const double radius = std::min(half.y(), half.z());
      shape = std::make_unique<btCapsuleShapeX>(btScalar(radius),
                                                btScalar(std::max(0.0, 2 * (half.x() - radius))));
    }
    if (kind.shape() == v1::BOX) shape->setMargin(btScalar(margin));
    btVector3 inertia;
    shape->calculateLocalInertia(btScalar(kind.mass_kg()), inertia);
    kind_shapes.push_back(std::move(shape));
    kind_inertia.push_back(inertia);
  }
  kind_adhesion_n.clear();
  for (const auto& kind : scenario.debris_kinds()) {
    kind_adhesion_n.push_back(kind.material().adhesion_n() + scenario.table().material().adhesion_n());
  }
  adhesive = std::any_of(kind_adhesion_n.begin(), kind_adhesion_n.end(), [](double f) { return f > 0.0; });
  kind_friction.clear();
  for (const auto& kind : scenario.debris_kinds()) {
    kind_friction.push_back(kind.material().friction() * scenario.table().material().friction());  // Bullet's combination
  }

  core::Rng rng(core::DeriveSeed(seed, kDebrisStream));
  for (const core::DebrisPlacement& p : core::PlaceDebris(scenario, rng)) {
    const auto& kind = scenario.debris_kinds(p.kind);
    Body b;
    b.kind = p.kind;
    btRigidBody::btRigidBodyConstructionInfo info(btScalar(kind.mass_kg()), nullptr,
                                                  kind_shapes[static_cast<size_t>(p.kind)].get(),
                                                  kind_inertia[static_cast<size_t>(p.kind)]);
    b.body = std::make_unique<btRigidBody>(info);
    // dropped from just above the pile's tops (on a flat top: 0.5 mm above it)
    Eigen::Isometry3d X_TD =
        PlanarPose(p.p_T.x, p.p_T.y, kind.size_z_m() / 2 + ts.pile().height_m() + 0.0005, p.yaw_rad);
    b.body->setWorldTransform(Bt(X_BT * X_TD));
    SetMaterial(*b.body, kind.material());
    b.body->setSleepingThresholds(btScalar(0.004), btScalar(0.1));
    if (!scenario.physics().debris_sleep()) b.body->setActivationState(DISABLE_DEACTIVATION);
    b.body->setDamping(btScalar(0.05), btScalar(0.2));
    const double size = std::min({kind.size_x_m(), kind.size_y_m(), kind.size_z_m()});
    b.body->setCcdMotionThreshold(btScalar(size / 2));
    b.body->setCcdSweptSphereRadius(btScalar(size / 3));
    b.body->setUserIndex(static_cast<int>(debris.size()));
    world->addRigidBody(b.body.get(), kGroupDebris, kGroupTable | kGroupDebris | kGroupArm);
    b.last = b.body->getWorldTransform();
    debris.push_back(std::move(b));
  }

  BuildArm();
  motion_rng.Seed(core::DeriveSeed(seed, kMotionStream));

  // home: above the start cell at the approach height, tool down
  const core::Vec2 c = grid.Centre(scenario.mdp().start_cell());
  p_cmd_B = X_BT * Eigen::Vector3d(c.x, c.y, scenario.arm().approach_height_m());
  z_cmd_B = -X_BT.linear().col(2);
  Eigen::VectorXd q0 = q_seed;
  const Eigen::Vector3d p_R = X_BR.inverse() * p_cmd_B;
  q0[0] = std::atan2(p_R.y(), p_R.x());
  q_cmd = SolveB(p_cmd_B, z_cmd_B, q0, 300, 1e-6).q;
  SetArm(q_cmd);

  // settle the debris with the arm holding still, then let resting bodies sleep
  const int settle_ticks = static_cast<int>(std::ceil(scenario.physics().settle_max_s() / dt));
  for (int i = 0; i < settle_ticks; ++i) {
    Tick(false);
    if (i % 24 == 23) {  // every 0.1 s: stop early once nothing moves
      bool moving = false;
      for (const Body& b : debris) {
        if (b.status == DebrisStatus::kOnTable &&
            (b.body->getLinearVelocity().length() > 0.002 || b.body->getAngularVelocity().length() > 0.05)) {
          moving = true;
          break;
        }
      }
      if (!moving) break;
    }
  }
  // what still creeps after settling is at rest for every purpose: let all of it sleep
  if (scenario.physics().debris_sleep()) {
    for (Body& b : debris) {
      if (b.status != DebrisStatus::kOnTable) continue;
      b.body->setLinearVelocity(btVector3(0, 0, 0));
      b.body->setAngularVelocity(btVector3(0, 0, 0));
      b.body->forceActivationState(ISLAND_SLEEPING);
    }
  }
  steps = 0;
  arm_table_contacts = 0;
  max_limit_violation = 0.0;
  bullet_wall_s = 0.0;
}

void SimWorld::Impl::BuildArm() {
  const int n = arm.num_joints();
  mb = std::make_unique<btMultiBody>(n, 0.0, btVector3(0, 0, 0), /*fixedBase=*/true,
                                     /*canSleep=*/false);
  mb->setBaseWorldTransform(Bt(X_BR));  // base COM frame = the root link frame
  for (int i = 0; i < n; ++i) {
    const ArmJoint& j = arm.joints()[static_cast<size_t>(i)];
    const ArmLink& link = arm.links()[static_cast<size_t>(i + 1)];
    const ComFrame& child = com[static_cast<size_t>(i + 1)];
    // the parent's COM frame: the root link frame for the base
    const Eigen::Isometry3d X_LpKp = i == 0 ? Eigen::Isometry3d::Identity() : com[static_cast<size_t>(i)].X_LK;
    const Eigen::Matrix3d R_KpKi = X_LpKp.linear().transpose() * j.X_PJ.linear() * child.X_LK.linear();
    const Eigen::Quaterniond rot_parent_to_this(R_KpKi.transpose());
    const Eigen::Vector3d axis_K = child.X_LK.linear().transpose() * j.axis_J;
    const Eigen::Vector3d parent_com_to_pivot_Kp =
        X_LpKp.linear().transpose() * (j.X_PJ.translation() - X_LpKp.translation());
    const Eigen::Vector3d pivot_to_com_Ki = child.X_LK.linear().transpose() * child.X_LK.translation();
    mb->setupRevolute(i, btScalar(link.mass_kg), Bt(child.principal_inertia), i - 1,
                      btQuaternion(btScalar(rot_parent_to_this.x()), btScalar(rot_parent_to_this.y()),
                                   btScalar(rot_parent_to_this.z()), btScalar(rot_parent_to_this.w())),
                      Bt(axis_K), Bt(parent_com_to_pivot_Kp), Bt(pivot_to_com_Ki),
                      /*disableParentCollision=*/true);
  }
  mb->finalizeMultiDof();
  mb->setHasSelfCollision(false);
  mb->setLinearDamping(0.0);
  mb->setAngularDamping(0.0);
  world->addMultiBody(mb.get());

  // colliders: each link's primitives in its COM frame
  for (int i = -1; i < n; ++i) {
    const ArmLink& link = arm.links()[static_cast<size_t>(i + 1)];
    if (link.collisions.empty()) continue;
    const Eigen::Isometry3d X_KL =
        i == -1 ? Eigen::Isometry3d::Identity() : com[static_cast<size_t>(i + 1)].X_LK.inverse();
    auto compound = std::make_unique<btCompoundShape>();
    for (const CollisionPrimitive& p : link.collisions) {
      std::unique_ptr<btCollisionShape> shape;
      switch (p.type) {
        case CollisionPrimitive::Type::kBox:
          shape = std::make_unique<btBoxShape>(Bt(Eigen::Vector3d(p.size / 2)));
          break;
        case CollisionPrimitive::Type::kCylinder:
          shape = std::make_unique<btCylinderShapeZ>(
              btVector3(btScalar(p.size.x()), btScalar(p.size.y()), btScalar(p.size.z() / 2)));
          break;
        case CollisionPrimitive::Type::kSphere:
          shape = std::make_unique<btSphereShape>(btScalar(p.size.x()));
          break;
      }
      shape->setMargin(btScalar(0.0005));
      compound->addChildShape(Bt(X_KL * p.X_LS), shape.get());
      primitive_shapes.push_back(std::move(shape));
    }
    auto col = std::make_unique<btMultiBodyLinkCollider>(mb.get(), i);
    col->setCollisionShape(compound.get());
    col->setFriction(btScalar(0.5));
    world->addCollisionObject(col.get(), kGroupArm, kGroupTable | kGroupDebris);
    if (i == -1) {
      // a fixed base is static: it must not merge simulation islands (nor wake debris)
      col->setCollisionFlags(col->getCollisionFlags() | btCollisionObject::CF_STATIC_OBJECT);
      mb->setBaseCollider(col.get());
    } else {
      mb->getLink(i).m_collider = col.get();
    }
    link_shapes.push_back(std::move(compound));
    colliders.push_back(std::move(col));
  }

  for (int i = 0; i < n; ++i) {
    const ArmJoint& j = arm.joints()[static_cast<size_t>(i)];
    auto motor = std::make_unique<btMultiBodyJointMotor>(mb.get(), i, btScalar(0.0),
                                                         btScalar(j.max_effort_nm * dt));
    world->addMultiBodyConstraint(motor.get());
    motors.push_back(std::move(motor));
    auto limit = std::make_unique<btMultiBodyJointLimitConstraint>(
        mb.get(), i, btScalar(j.lower_rad), btScalar(j.upper_rad));
    world->addMultiBodyConstraint(limit.get());
    limits.push_back(std::move(limit));
  }
}

void SimWorld::Impl::BuildTableShape() {
  const auto& ts = scenario.table();
  table_box = std::make_unique<btBoxShape>(
      btVector3(btScalar(ts.size_x_m() / 2), btScalar(ts.size_y_m() / 2), btScalar(kTableThickness / 2)));
  table_box->setMargin(btScalar(0.0005));
  const int64_t bumps = core::PileBumps(ts);
  if (bumps == 0) return;
  // the pile: a sphere per bump, its centre below the top so that its cap stands h in [H/2, H]
  // above it, moved off its grid point by up to a quarter spacing; the same bumps every episode
  const v1::Pile& pile = ts.pile();
  const double s = pile.spacing_m(), r = pile.radius_m(), H = pile.height_m();
  const int nx = static_cast<int>(std::floor(ts.size_x_m() / s)), ny = static_cast<int>(std::floor(ts.size_y_m() / s));
  bump_shape = std::make_unique<btSphereShape>(btScalar(r));
  table_compound = std::make_unique<btCompoundShape>(true, static_cast<int>(bumps) + 1);
  table_compound->addChildShape(btTransform::getIdentity(), table_box.get());
  core::Rng rng(core::DeriveSeed(0, kPileStream));
  const double x0 = -nx * s / 2, y0 = -ny * s / 2;  // the bumps' grid, centred on the top
  for (int iy = 0; iy < ny; ++iy) {
    for (int ix = 0; ix < nx; ++ix) {
      const double x = x0 + (ix + 0.5) * s + rng.Uniform(-s / 4, s / 4);
      const double y = y0 + (iy + 0.5) * s + rng.Uniform(-s / 4, s / 4);
      const double h = rng.Uniform(H / 2, H);
      btTransform X;
      X.setIdentity();
      X.setOrigin(btVector3(btScalar(x), btScalar(y), btScalar(kTableThickness / 2 + h - r)));
      table_compound->addChildShape(X, bump_shape.get());
    }
  }
}

void SimWorld::Impl::SetArm(const Eigen::VectorXd& q) {
  for (int i = 0; i < arm.num_joints(); ++i) {
    mb->setJointPos(i, btScalar(q[i]));
    mb->setJointVel(i, 0);
    motors[static_cast<size_t>(i)]->setPositionTarget(btScalar(q[i]), btScalar(1.0));
    motors[static_cast<size_t>(i)]->setVelocityTarget(0, btScalar(1.0));
  }
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_m;
  mb->forwardKinematics(scratch_q, scratch_m);
  mb->updateCollisionObjectWorldTransforms(scratch_q, scratch_m);
}

Eigen::Isometry3d SimWorld::Impl::ToolPoseB() const {
  const int last = arm.num_joints() - 1;
  const Eigen::Isometry3d X_BK = Eig(mb->getLink(last).m_cachedWorldTransform);
  return X_BK * com[static_cast<size_t>(last + 1)].X_LK.inverse() * arm.X_LastTool();
}

void SimWorld::Impl::ApplyVacuum() {
  const auto& v = scenario.vacuum();
  const Eigen::Isometry3d X_BTool = ToolPoseB();
  const Eigen::Vector3d c = X_BTool.translation();
  const Eigen::Vector3d z = X_BTool.linear().col(2);  // out of the mouth
  const double r2 = v.mouth_radius_m() * v.mouth_radius_m();
  const double range = std::max(v.suction_range_m(), v.mouth_radius_m() * 1.01);
  if (adhesive) FindTouching();
  const Eigen::Vector3d up = X_BT.linear().col(2);
  for (size_t index = 0; index < debris.size(); ++index) {
    Body& b = debris[index];
    if (b.status != DebrisStatus::kOnTable) continue;
    const Eigen::Vector3d p = Eig(b.body->getWorldTransform().getOrigin());
    const double d = (c - p).norm();
    if (d >= range) continue;
    // captured: the centre is inside the tube, past the capture depth
    const double depth = -(p - c).dot(z);
    const Eigen::Vector3d radial = (p - c) - (p - c).dot(z) * z;
    if (depth > v.capture_depth_m() && radial.norm() < v.mouth_radius_m()) {
      b.status = DebrisStatus::kCaptured;
      b.last = b.body->getWorldTransform();
      world->removeRigidBody(b.body.get());
      continue;
    }
    // airflow: under the mouth it lifts into the tube (parabolic profile across the mouth),
    // outside it drags along the surface toward the axis, both weaker with the gap below the
    // mouth; the surface drag has to beat friction, the lift has to beat weight
    const double rho = radial.norm();
    const double gap = std::max(0.0, -depth);  // mouth plane above the body's centre
    const double gap_falloff = r2 / (r2 + gap * gap);
    Eigen::Vector3d force;
    if (rho < v.mouth_radius_m()) {
      const double u = rho / v.mouth_radius_m();
      force = -z * (v.suction_force_n() * (1.0 - u * u) * gap_falloff);
    } else {
      const double reach = (rho - v.mouth_radius_m()) / (range - v.mouth_radius_m());
      const double f = v.suction_force_n() * v.surface_drag_ratio() * (v.mouth_radius_m() / rho) *
                       std::max(0.0, 1.0 - reach) * gap_falloff;
      force = -radial / rho * f;
    }
    // adhesion, on a body touching the table: the airflow has to overcome it before the body
    // moves — it takes up to adhesion of the lift off the surface, and adds friction·adhesion to
    // what holds the body against the drag along it (a reaction like static friction's: it
    // never pushes the body into the table)
    const double adhesion = adhesive && touching[index] ? kind_adhesion_n[static_cast<size_t>(b.kind)] : 0.0;
    if (adhesion > 0.0) {
      const double lift = force.dot(up);
      const Eigen::Vector3d along = force - lift * up;
      const double grip = kind_friction[static_cast<size_t>(b.kind)] * adhesion;
      const double drag = along.norm();
      force = std::max(0.0, lift - adhesion) * up + (drag > grip ? Eigen::Vector3d((1.0 - grip / drag) * along) : Eigen::Vector3d::Zero());
      if (lift <= adhesion && drag <= grip) continue;  // held: nothing moves it, let it sleep
    }
    b.body->activate(true);
    b.body->applyCentralForce(Bt(force));
  }
}

void SimWorld::Impl::UpdateDebrisStatus() {
  const Eigen::Isometry3d X_TB = X_BT.inverse();
  for (Body& b : debris) {
    if (b.status != DebrisStatus::kOnTable) continue;
    const Eigen::Vector3d p_T = X_TB * Eig(b.body->getWorldTransform().getOrigin());
    if (p_T.z() < -0.02) {  // below the table top: it fell off
      b.status = DebrisStatus::kFallen;
      b.last = b.body->getWorldTransform();
      world->removeRigidBody(b.body.get());
    }
  }
}

void SimWorld::Impl::SleepSlowDebris() {
  if (!scenario.physics().debris_sleep()) return;
  for (Body& b : debris) {
    if (b.status != DebrisStatus::kOnTable || !b.body->isActive()) continue;
    if (b.body->getLinearVelocity().length() < 0.005 && b.body->getAngularVelocity().length() < 0.2) {
      b.body->setLinearVelocity(btVector3(0, 0, 0));
      b.body->setAngularVelocity(btVector3(0, 0, 0));
      b.body->forceActivationState(ISLAND_SLEEPING);
    }
  }
}

void SimWorld::Impl::FindTouching() {
  // from the contacts of the last step: the bodies touching the table (a contact point within
  // kAdhesionRange: adhesion is short-ranged)
  constexpr double kAdhesionRange = 0.0005;  // m
  touching.assign(debris.size(), 0);
  const int manifolds = dispatcher->getNumManifolds();
  for (int i = 0; i < manifolds; ++i) {
    const btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
    const btCollisionObject* other = m->getBody0() == table.get() ? m->getBody1()
                                     : m->getBody1() == table.get() ? m->getBody0()
                                                                    : nullptr;
    const btRigidBody* body = other ? btRigidBody::upcast(other) : nullptr;
    if (body == nullptr || body == table.get()) continue;
    const int index = body->getUserIndex();
    if (index < 0 || static_cast<size_t>(index) >= debris.size() || debris[static_cast<size_t>(index)].body.get() != body) continue;
    for (int c = 0; c < m->getNumContacts(); ++c) {
      if (m->getContactPoint(c).getDistance() <= kAdhesionRange) touching[static_cast<size_t>(index)] = 1;
    }
  }
}

bool SimWorld::Impl::AllDebrisAtRest() const {
  for (const Body& b : debris) {
    if (b.status == DebrisStatus::kOnTable && b.body->isActive()) return false;
  }
  return true;
}

void SimWorld::Impl::MoveArmFreely(const Eigen::VectorXd& q) {
  SetArm(q);
  ++steps;
  TrackJointLimits();
}

void SimWorld::Impl::TrackJointLimits() {
  for (int i = 0; i < arm.num_joints(); ++i) {
    const ArmJoint& j = arm.joints()[static_cast<size_t>(i)];
    const double q = mb->getJointPos(i);
    max_limit_violation = std::max({max_limit_violation, j.lower_rad - q, q - j.upper_rad});
  }
}

void SimWorld::Impl::Tick(bool vacuum_on) {
  if (vacuum_on) ApplyVacuum();
  const auto t0 = std::chrono::steady_clock::now();
  world->stepSimulation(btScalar(dt), 0, btScalar(dt));
  bullet_wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ++steps;
  UpdateDebrisStatus();
  // arm-table contacts and joint limits
  const int manifolds = dispatcher->getNumManifolds();
  for (int i = 0; i < manifolds; ++i) {
    const btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
    const bool table_pair = m->getBody0() == table.get() || m->getBody1() == table.get();
    const bool arm_pair = btMultiBodyLinkCollider::upcast(m->getBody0()) != nullptr ||
                          btMultiBodyLinkCollider::upcast(m->getBody1()) != nullptr;
    if (!table_pair || !arm_pair) continue;
    for (int c = 0; c < m->getNumContacts(); ++c) {
      if (m->getContactPoint(c).getDistance() < 0) ++arm_table_contacts;
    }
  }
  TrackJointLimits();
}

SimWorld::SimWorld(const core::Scenario& scenario) : impl_(std::make_unique<Impl>(scenario)) {
  impl_->Build(0);
}

SimWorld::~SimWorld() = default;

void SimWorld::Reset(uint64_t seed) { impl_->Build(seed); }

robot::ExecStatus SimWorld::Execute(const robot::ToolPath& path, const std::atomic<bool>* abort) {
  Impl& w = *impl_;
  robot::ExecStatus status;
  if (std::string why = robot::ValidateToolPath(path, kMaxToolSpeed); !why.empty()) {
    status.code = robot::ExecStatus::Code::kInvalidPath;
    status.message = why;
    return status;
  }
  // execution noise: the whole path shifted in the table plane
  const double sigma = w.scenario.arm().motion_noise_m();
  const Eigen::Vector3d offset_B =
      w.X_BT.linear() * Eigen::Vector3d(sigma * w.motion_rng.Normal(), sigma * w.motion_rng.Normal(), 0.0);
  // every waypoint must be reachable before anything moves
  Eigen::VectorXd q = w.q_cmd;
  for (size_t i = 0; i < path.waypoints.size(); ++i) {
    const robot::Waypoint& wp = path.waypoints[i];
    const ArmModel::IkResult ik = w.SolveB(wp.p_BTool + offset_B, wp.z_BTool, q, 200, 1e-5);
    if (ik.position_error_m > kReachTolerance || ik.axis_error_rad > kAxisTolerance) {
      // both misses named, each with its limit: at the workspace's rim the position is reached
      // with the tool tilted (a miss of 0.0004 mm once read as the reason)
      std::ostringstream m;
      m << "waypoints[" << i << "] at (" << wp.p_BTool.x() << ", " << wp.p_BTool.y() << ", "
        << wp.p_BTool.z() << ") m in the base frame is out of reach (missed by "
        << ik.position_error_m * 1000 << " mm, at most " << kReachTolerance * 1000 << " mm, and the tool's axis by "
        << ik.axis_error_rad * 180.0 / M_PI << " degrees, at most " << kAxisTolerance * 180.0 / M_PI << ")";
      status.code = robot::ExecStatus::Code::kUnreachable;
      status.message = m.str();
      return status;
    }
    q = ik.q;
  }
  int64_t ticks = 0;
  const Eigen::Isometry3d X_TB = w.X_BT.inverse();
  const double clear_m = w.scenario.arm().approach_height_m() - 1e-6;
  for (const robot::Waypoint& wp : path.waypoints) {
    const Eigen::Vector3d p0 = w.p_cmd_B, p1 = wp.p_BTool + offset_B;
    const Eigen::Vector3d z0 = w.z_cmd_B, z1 = wp.z_BTool;
    // free space: the vacuum off, the tool at least the approach height above the table all
    // the segment long (a straight line between two such points), and every body at rest — no
    // force reaches anything but the arm, so the arm follows its commanded path kinematically
    // and the world is not stepped (the clock is): travel and retract are most of a clean's ticks
    const bool free_space = !wp.vacuum_on && (X_TB * p0).z() >= clear_m && (X_TB * p1).z() >= clear_m && w.AllDebrisAtRest();
    // ticks for the segment; a length that is a whole number of ticks (a cell's sweep) must not
    // gain one from rounding noise in the path (a pose sent as a quaternion and back)
    const int n = std::max(1, static_cast<int>(std::ceil((p1 - p0).norm() / (wp.speed_mps * w.dt) - 1e-6)));
    for (int k = 1; k <= n; ++k) {
      if (abort != nullptr && abort->load(std::memory_order_relaxed)) {
        status.code = robot::ExecStatus::Code::kStopped;
        status.message = "stopped during waypoints[" + std::to_string(status.waypoints_done) + "]";
        status.seconds = static_cast<double>(ticks) * w.dt;
        return status;
      }
      const double s = static_cast<double>(k) / n;
      const Eigen::Vector3d p = p0 + s * (p1 - p0);
      const Eigen::Vector3d z = (z0 + s * (z1 - z0)).normalized();
      const Eigen::VectorXd q_next = w.SolveB(p, z, w.q_cmd, 4, 1e-6).q;
      for (int j = 0; j < w.arm.num_joints(); ++j) {
        w.motors[static_cast<size_t>(j)]->setPositionTarget(btScalar(q_next[j]), btScalar(1.0));
        w.motors[static_cast<size_t>(j)]->setVelocityTarget(btScalar((q_next[j] - w.q_cmd[j]) / w.dt),
                                                            btScalar(1.0));
      }
      w.q_cmd = q_next;
      if (free_space) {
        w.MoveArmFreely(q_next);
      } else {
        w.Tick(wp.vacuum_on);
      }
      ++ticks;
    }
    w.p_cmd_B = p1;
    w.z_cmd_B = z1;
    ++status.waypoints_done;
  }
  w.SleepSlowDebris();
  status.seconds = static_cast<double>(ticks) * w.dt;
  return status;
}

void SimWorld::StepIdle(double seconds) {
  const int n = static_cast<int>(std::ceil(seconds / impl_->dt));
  for (int i = 0; i < n; ++i) impl_->Tick(false);
}

const core::Scenario& SimWorld::scenario() const { return impl_->scenario; }
const core::CellGrid& SimWorld::grid() const { return impl_->grid; }
const ArmModel& SimWorld::arm() const { return impl_->arm; }
const Eigen::Isometry3d& SimWorld::X_BT() const { return impl_->X_BT; }
const Eigen::Isometry3d& SimWorld::X_BR() const { return impl_->X_BR; }
uint64_t SimWorld::StateHash() const {
  core::StateHasher h;
  const Impl& m = *impl_;
  auto body = [&h](const btCollisionObject& b, const btVector3& v, const btVector3& w) {
    const btTransform& x = b.getWorldTransform();
    for (int r = 0; r < 3; ++r) h.Add(x.getBasis()[r].x()), h.Add(x.getBasis()[r].y()), h.Add(x.getBasis()[r].z());
    h.Add(x.getOrigin().x()), h.Add(x.getOrigin().y()), h.Add(x.getOrigin().z());
    h.Add(v.x()), h.Add(v.y()), h.Add(v.z()), h.Add(w.x()), h.Add(w.y()), h.Add(w.z());
    h.Add(b.getActivationState());
  };
  for (const Impl::Body& b : m.debris) {
    h.Add(static_cast<int>(b.status));
    if (b.status == DebrisStatus::kOnTable) {
      body(*b.body, b.body->getLinearVelocity(), b.body->getAngularVelocity());
    } else {
      h.Add(b.last.getOrigin().x()), h.Add(b.last.getOrigin().y()), h.Add(b.last.getOrigin().z());
    }
  }
  if (m.mb) {
    for (int i = 0; i < m.mb->getNumLinks(); ++i) h.Add(m.mb->getJointPos(i)), h.Add(m.mb->getJointVel(i));
  }
  h.Add(std::span<const double>(m.q_cmd.data(), static_cast<size_t>(m.q_cmd.size())));
  h.Add(std::span<const double>(m.p_cmd_B.data(), 3));
  h.Add(std::span<const double>(m.z_cmd_B.data(), 3));
  for (uint64_t w : m.motion_rng.state()) h.Add(w);
  h.Add(m.steps);
  return h.Digest();
}

double SimWorld::time_s() const { return static_cast<double>(impl_->steps) * impl_->dt; }
int64_t SimWorld::steps() const { return impl_->steps; }
int64_t SimWorld::arm_table_contacts() const { return impl_->arm_table_contacts; }
double SimWorld::max_limit_violation_rad() const { return impl_->max_limit_violation; }
double SimWorld::bullet_wall_s() const { return impl_->bullet_wall_s; }


Eigen::VectorXd SimWorld::JointPositions() const {
  Eigen::VectorXd q(impl_->arm.num_joints());
  for (int i = 0; i < q.size(); ++i) q[i] = impl_->mb->getJointPos(static_cast<int>(i));
  return q;
}

Eigen::Isometry3d SimWorld::ToolPose() const { return impl_->ToolPoseB(); }

std::vector<Eigen::Isometry3d> SimWorld::LinkPoses() const {
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < impl_->arm.num_joints(); ++i) {
    poses.push_back(Eig(impl_->mb->getLink(i).m_cachedWorldTransform) *
                    impl_->com[static_cast<size_t>(i + 1)].X_LK.inverse());
  }
  return poses;
}

std::vector<DebrisState> SimWorld::Debris() const {
  std::vector<DebrisState> out;
  const Eigen::Isometry3d X_TB = impl_->X_BT.inverse();
  for (const Impl::Body& b : impl_->debris) {
    DebrisState s;
    s.kind = b.kind;
    s.status = b.status;
    s.X_BD = Eig(b.status == DebrisStatus::kOnTable ? b.body->getWorldTransform() : b.last);
    const Eigen::Vector3d p_T = X_TB * s.X_BD.translation();
    s.cell = b.status == DebrisStatus::kOnTable ? impl_->grid.CellAt({p_T.x(), p_T.y()}) : -1;
    out.push_back(s);
  }
  return out;
}

SimGroundTruth SimWorld::GroundTruth() const {
  SimGroundTruth g;
  const size_t kinds = static_cast<size_t>(impl_->scenario.debris_kinds_size());
  g.on_table_per_kind.assign(kinds, 0);
  g.captured_per_kind.assign(kinds, 0);
  g.fallen_per_kind.assign(kinds, 0);
  g.on_table_per_cell.assign(static_cast<size_t>(impl_->grid.num_cells()), 0);
  int not_removed = 0;
  for (const DebrisState& d : Debris()) {
    ++g.initial;
    const size_t k = static_cast<size_t>(d.kind);
    switch (d.status) {
      case DebrisStatus::kOnTable:
        ++g.on_table_per_kind[k];
        ++not_removed;
        if (d.cell >= 0) ++g.on_table_per_cell[static_cast<size_t>(d.cell)];
        break;
      case DebrisStatus::kCaptured:
        ++g.captured_per_kind[k];
        break;
      case DebrisStatus::kFallen:
        ++g.fallen_per_kind[k];
        ++not_removed;
        break;
    }
  }
  g.dirt_fraction = g.initial > 0 ? static_cast<double>(not_removed) / g.initial : 0.0;
  return g;
}

}  // namespace cleanarena::sim
