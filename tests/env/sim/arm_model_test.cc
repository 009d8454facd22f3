#include "env/sim/arm_model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "env/core/rng.h"
#include "env/core/scenario.h"

namespace cleanarena::sim {
namespace {

using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

constexpr const char* kShippedArm = "robots/cleanarena_arm.urdf";

ArmModel DefaultArm() { return ArmModel::FromUrdf(core::ReadDataFile(kShippedArm, "arm.urdf"), kShippedArm, "nozzle_mouth"); }

// A URDF written by a test (outside the data directory): read as is.
ArmModel FromFile(const std::string& path, const std::string& tool_link) {
  std::ifstream in(path);
  std::ostringstream text;
  text << in.rdbuf();
  return ArmModel::FromUrdf(text.str(), path, tool_link);
}

Eigen::VectorXd RandomQ(const ArmModel& arm, core::Rng& rng, double shrink = 0.8) {
  Eigen::VectorXd q(arm.num_joints());
  for (int i = 0; i < q.size(); ++i) {
    const ArmJoint& j = arm.joints()[static_cast<size_t>(i)];
    q[i] = shrink * rng.Uniform(j.lower_rad, j.upper_rad);
  }
  return q;
}

TEST(ArmModelTest, ParsesTheShippedArm) {
  const ArmModel arm = DefaultArm();
  EXPECT_EQ(arm.num_joints(), 5);
  EXPECT_EQ(arm.joints()[0].name, "base_yaw");
  EXPECT_EQ(arm.links().size(), 6u);
  for (size_t i = 1; i < arm.links().size(); ++i) EXPECT_GT(arm.links()[i].mass_kg, 0.0);
  // at q = 0 the nozzle points straight down, 0.10 m below the nozzle roll joint
  const Eigen::Isometry3d X = arm.ToolPose(Eigen::VectorXd::Zero(5));
  EXPECT_NEAR(X.translation().x(), 0.45 + 0.40 + 0.05, 1e-12);
  EXPECT_NEAR(X.translation().z(), 0.95 + 0.05 - 0.10, 1e-12);
  EXPECT_NEAR(X.linear().col(2).z(), -1.0, 1e-12);
  // the nozzle's lower part is an open ring of boxes around the mouth
  EXPECT_GE(arm.links().back().collisions.size(), 9u);
}

TEST(ArmModelTest, JacobianMatchesFiniteDifferences) {
  const ArmModel arm = DefaultArm();
  core::Rng rng(3);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd q = RandomQ(arm, rng);
    const auto J = arm.ToolJacobian(q);
    const Eigen::Isometry3d X0 = arm.ToolPose(q);
    for (int i = 0; i < arm.num_joints(); ++i) {
      Eigen::VectorXd dq = q;
      const double h = 1e-6;
      dq[i] += h;
      const Eigen::Isometry3d X1 = arm.ToolPose(dq);
      const Eigen::Vector3d v = (X1.translation() - X0.translation()) / h;
      const Eigen::AngleAxisd w(X1.linear() * X0.linear().transpose());
      EXPECT_LT((v - J.block<3, 1>(0, i)).norm(), 1e-5);
      EXPECT_LT((w.axis() * w.angle() / h - J.block<3, 1>(3, i)).norm(), 1e-5);
    }
  }
}

TEST(ArmModelTest, IkRecoversReachablePosesWithinLimits) {
  const ArmModel arm = DefaultArm();
  core::Rng rng(5);
  Eigen::VectorXd seed = Eigen::VectorXd::Zero(5);
  seed << 0.0, -0.4, 1.2, -0.8, 0.0;
  int solved = 0;
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::VectorXd q = seed;
    q[0] = rng.Uniform(-0.6, 0.6);
    q[1] += rng.Uniform(-0.2, 0.2);
    q[2] += rng.Uniform(-0.3, 0.3);
    q[3] = -(q[1] + q[2]) + rng.Uniform(-0.2, 0.2);
    const Eigen::Isometry3d target = arm.ToolPose(q);
    Eigen::VectorXd start = seed;
    start[0] = q[0] + 0.1;
    const auto ik = arm.SolveTool(target.translation(), target.linear().col(2), start, 200);
    solved += ik.converged;
    EXPECT_TRUE(ik.converged) << "trial " << trial << " error " << ik.position_error_m;
    EXPECT_LT((arm.ToolPose(ik.q).translation() - target.translation()).norm(), 1e-5);
    EXPECT_EQ(arm.Clamp(ik.q), ik.q);
  }
  EXPECT_EQ(solved, 20);
}

TEST(ArmModelTest, IkReportsUnreachableTargets) {
  const ArmModel arm = DefaultArm();
  const auto ik = arm.SolveTool(Eigen::Vector3d(2.0, 0, 0.8), -Eigen::Vector3d::UnitZ(),
                                Eigen::VectorXd::Zero(5), 200);
  EXPECT_FALSE(ik.converged);
  EXPECT_GT(ik.position_error_m, 0.5);
}

class BadUrdfTest : public ::testing::Test {
 protected:
  std::string Write(const std::string& text) {
    path_ = std::filesystem::temp_directory_path() /
            ("cleanarena_bad_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + ".urdf");
    std::ofstream(path_) << text;
    return path_.string();
  }
  void TearDown() override { std::filesystem::remove(path_); }
  std::filesystem::path path_;
};

TEST_F(BadUrdfTest, UnparseableFileIsAClearError) {
  const std::string p = Write("<robot name='x'><link name='a'></robot");
  EXPECT_THAT([&] { FromFile(p, "a"); }, ThrowsMessage<std::invalid_argument>(HasSubstr("not a valid URDF")));
}

TEST_F(BadUrdfTest, MissingToolLinkAndMasslessLinksAreRejected) {
  const std::string p = Write(R"(<robot name="r">
    <link name="base"/>
    <joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    <link name="a"/>
  </robot>)");
  EXPECT_THAT([&] { FromFile(p, "a"); },
              ThrowsMessage<std::invalid_argument>(HasSubstr("has no mass")));
  EXPECT_THAT([&] { ArmModel::FromUrdf(core::ReadDataFile(kShippedArm, "arm.urdf"), kShippedArm, "gripper"); },
              ThrowsMessage<std::invalid_argument>(HasSubstr("arm.tool_link = gripper")));
}

}  // namespace
}  // namespace cleanarena::sim
