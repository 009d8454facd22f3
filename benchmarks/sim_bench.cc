// The Bullet world's costs against their floors, measured in the same run:
//  physics_step_N: one 240 Hz step of the world with N awake debris (arm included) vs a bare
//    btDiscreteDynamicsWorld holding the same table and debris bodies (same shapes, poses,
//    materials, broadphase bounds, solver iterations), also awake; its counter
//    x_its_own_bullet: the step against its own stepSimulation inside it (the arm's
//    multibody included), what the world's bookkeeping adds.
//  clean_cell_200: one "clean cell" action end to end (IK per tick, motors, vacuum, capture)
//    with 200 debris; its floor is the time Bullet's own stepSimulation took inside those
//    same actions, i.e. the bare stepping of the same bodies for the same simulated time.
#include <benchmark/benchmark.h>

#include <btBulletDynamicsCommon.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "env/core/scenario.h"
#include "env/robot/cleaning_motion.h"
#include "env/sim/sim_world.h"

namespace cleanarena {
namespace {

core::Scenario WithDebris(int count, bool sleep) {
  core::Scenario s = core::LoadScenario(core::kDefaultScenario);
  s.clear_debris();
  // four clusters spread over the table
  const double centres[4][2] = {{-0.07, -0.12}, {0.07, -0.05}, {-0.05, 0.06}, {0.06, 0.15}};
  for (int i = 0; i < 4; ++i) {
    auto* c = s.add_debris();
    c->set_kind(s.debris_kinds(0).name());
    c->set_count(count / 4 + (i < count % 4 ? 1 : 0));
    c->set_center_x_m(centres[i][0]);
    c->set_center_y_m(centres[i][1]);
    c->set_spread_m(0.025);
  }
  s.mutable_physics()->set_debris_sleep(sleep);
  return s;
}

void PhysicsStepOurs(benchmark::State& state, int debris) {
  sim::SimWorld w(WithDebris(debris, /*sleep=*/false));
  w.Reset(0);
  const double dt = w.scenario().physics().time_step_s();
  const double bullet0 = w.bullet_wall_s();
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) w.StepIdle(dt);
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  state.SetItemsProcessed(state.iterations());
  // the same world's own stepSimulation (the arm included, which the floor's world lacks):
  // what the world's bookkeeping around it costs, as a ratio
  state.counters["x_its_own_bullet"] = total / (w.bullet_wall_s() - bullet0);
}

// A bare Bullet world with the same table and debris as SimWorld after Reset(0).
struct BareWorld {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  std::unique_ptr<btAxisSweep3> broadphase;
  btSequentialImpulseConstraintSolver solver;
  std::unique_ptr<btDiscreteDynamicsWorld> world;
  std::unique_ptr<btBoxShape> table_shape;
  std::unique_ptr<btCapsuleShapeX> bean_shape;
  std::vector<std::unique_ptr<btRigidBody>> bodies;

  explicit BareWorld(const sim::SimWorld& w) {
    const core::Scenario& s = w.scenario();
    const Eigen::Vector3d t = w.X_BT().translation(), r = w.X_BR().translation();
    const Eigen::Vector3d lo = t.cwiseMin(r).array() - 1.5, hi = t.cwiseMax(r).array() + 1.5;
    broadphase = std::make_unique<btAxisSweep3>(btVector3(lo.x(), lo.y(), lo.z()),
                                                btVector3(hi.x(), hi.y(), hi.z()), 4096);
    world = std::make_unique<btDiscreteDynamicsWorld>(&dispatcher, broadphase.get(), &solver, &config);
    world->setGravity(btVector3(0, 0, btScalar(-9.81)));
    auto material = [](btCollisionObject& o, const v1::Material& m) {
      o.setFriction(btScalar(m.friction()));
      o.setRollingFriction(btScalar(m.rolling_friction()));
      o.setSpinningFriction(btScalar(m.spinning_friction()));
      o.setRestitution(btScalar(m.restitution()));
    };
    table_shape = std::make_unique<btBoxShape>(
        btVector3(btScalar(s.table().size_x_m() / 2), btScalar(s.table().size_y_m() / 2), btScalar(0.02)));
    table_shape->setMargin(btScalar(0.0005));
    auto table = std::make_unique<btRigidBody>(0.0, nullptr, table_shape.get());
    table->setWorldTransform(btTransform(btQuaternion::getIdentity(), btVector3(t.x(), t.y(), t.z() - 0.02)));
    material(*table, s.table().material());
    world->addRigidBody(table.get());
    bodies.push_back(std::move(table));
    const auto& kind = s.debris_kinds(0);
    const double radius = std::min(kind.size_y_m(), kind.size_z_m()) / 2;
    bean_shape = std::make_unique<btCapsuleShapeX>(btScalar(radius), btScalar(kind.size_x_m() - 2 * radius));
    btVector3 inertia;
    bean_shape->calculateLocalInertia(btScalar(kind.mass_kg()), inertia);
    for (const sim::DebrisState& d : w.Debris()) {
      btRigidBody::btRigidBodyConstructionInfo info(btScalar(kind.mass_kg()), nullptr, bean_shape.get(), inertia);
      auto body = std::make_unique<btRigidBody>(info);
      const Eigen::Quaterniond q(d.X_BD.linear());
      const Eigen::Vector3d p = d.X_BD.translation();
      body->setWorldTransform(btTransform(btQuaternion(q.x(), q.y(), q.z(), q.w()), btVector3(p.x(), p.y(), p.z())));
      material(*body, kind.material());
      body->setDamping(btScalar(0.05), btScalar(0.2));
      body->setActivationState(DISABLE_DEACTIVATION);
      world->addRigidBody(body.get());
      bodies.push_back(std::move(body));
    }
  }
  ~BareWorld() {
    for (auto& b : bodies) world->removeRigidBody(b.get());
  }
};

void PhysicsStepFloor(benchmark::State& state, int debris) {
  sim::SimWorld w(WithDebris(debris, /*sleep=*/false));
  w.Reset(0);
  BareWorld bare(w);
  const btScalar dt = btScalar(w.scenario().physics().time_step_s());
  for (auto _ : state) bare.world->stepSimulation(dt, 0, dt);
  state.SetItemsProcessed(state.iterations());
}

// One clean action per iteration on a fresh episode, at its dirtiest cell; manual time is
// either the whole action (ours) or Bullet's stepping inside it (floor).
// `adhesion_n` > 0: the same with the beans held by it (docs/scenarios.md): what finding the
// bodies that touch the table, every tick the vacuum is on, costs.
void CleanCell(benchmark::State& state, bool floor, double adhesion_n = 0.0) {
  core::Scenario s = WithDebris(200, /*sleep=*/true);
  s.mutable_debris_kinds(0)->mutable_material()->set_adhesion_n(adhesion_n);
  sim::SimWorld w(s);
  const robot::CleaningMotion motion = robot::MakeCleaningMotion(w.scenario());
  uint64_t seed = 0;
  double sim_seconds = 0;
  for (auto _ : state) {
    w.Reset(seed++ % 8);
    const auto& per_cell = w.GroundTruth().on_table_per_cell;
    const int cell = static_cast<int>(std::max_element(per_cell.begin(), per_cell.end()) - per_cell.begin());
    const robot::ToolPath path = robot::CleanCellPath(w.X_BT(), w.grid(), cell, motion);
    const auto t0 = std::chrono::steady_clock::now();
    const robot::ExecStatus st = w.Execute(path);
    const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!st.ok()) state.SkipWithError(st.message.c_str());
    sim_seconds += st.seconds;
    state.SetIterationTime(floor ? w.bullet_wall_s() : total);
  }
  state.counters["sim_s_per_action"] = sim_seconds / static_cast<double>(state.iterations());
}

}  // namespace
}  // namespace cleanarena

int main(int argc, char** argv) {
  using namespace cleanarena;
  for (int n : {50, 200, 1000}) {
    const std::string name = "physics_step_" + std::to_string(n);
    benchmark::RegisterBenchmark((name + "/ours").c_str(), [n](benchmark::State& s) { PhysicsStepOurs(s, n); })
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((name + "/floor").c_str(), [n](benchmark::State& s) { PhysicsStepFloor(s, n); })
        ->Unit(benchmark::kMicrosecond);
  }
  benchmark::RegisterBenchmark("clean_cell_200/ours", [](benchmark::State& s) { CleanCell(s, false); })
      ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(16)->Name("clean_cell_200/ours");
  benchmark::RegisterBenchmark("clean_cell_200/floor", [](benchmark::State& s) { CleanCell(s, true); })
      ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(16)->Name("clean_cell_200/floor");
  benchmark::RegisterBenchmark("clean_cell_200_adhesive/ours", [](benchmark::State& s) { CleanCell(s, false, 0.005); })
      ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(16)->Name("clean_cell_200_adhesive/ours");
  benchmark::RegisterBenchmark("clean_cell_200_adhesive/floor", [](benchmark::State& s) { CleanCell(s, true, 0.005); })
      ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(16)->Name("clean_cell_200_adhesive/floor");
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
