#pragma once

/// The arm's kinematic and inertial model, read from a URDF (Debian's urdfdom) and
/// independent of Bullet: forward kinematics, the geometric Jacobian and damped-least-squares
/// inverse kinematics for the nozzle. The Bullet multibody is built from the same model.
///
/// Frames: R, the URDF root link (placed in the robot base frame B by the scenario);
/// L_i, the frame of movable link i (its joint frame, as in URDF); tool, the frame of the
/// scenario's tool_link (nozzle mouth centre, z out of the mouth). Lengths in metres,
/// angles in radians, masses in kilograms.

#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace cleanarena::sim {

/// A collision primitive of a link, in the link's frame.
struct CollisionPrimitive {
  enum class Type { kBox, kCylinder, kSphere };
  Type type = Type::kBox;
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  // box: full extents; cylinder: (r, r, length) along z; sphere: (r, r, r)
  Eigen::Isometry3d X_LS = Eigen::Isometry3d::Identity();
};

/// A rigid link with the fixed links below it merged in.
struct ArmLink {
  std::string name;
  double mass_kg = 0.0;
  Eigen::Vector3d p_LCom_L = Eigen::Vector3d::Zero();       // centre of mass
  Eigen::Matrix3d inertia_Com_L = Eigen::Matrix3d::Zero();  // about the COM, link axes, kg m²
  std::vector<CollisionPrimitive> collisions;
};

/// A revolute joint; the child link's frame is the joint frame (URDF convention).
struct ArmJoint {
  std::string name;
  Eigen::Isometry3d X_PJ = Eigen::Isometry3d::Identity();  // joint frame in the parent link at q = 0
  Eigen::Vector3d axis_J = Eigen::Vector3d::UnitZ();        // unit rotation axis, joint frame
  double lower_rad = 0.0;
  double upper_rad = 0.0;
  double max_velocity_radps = 0.0;
  double max_effort_nm = 0.0;
};

class ArmModel {
 public:
  /// Parses a URDF (its text; `origin` names it in messages, as the scenario's arm.urdf does)
  /// describing a serial chain of revolute (or continuous) joints from its root link to
  /// `tool_link`; fixed joints are merged into their parent link. Throws std::invalid_argument
  /// naming the file and the problem (unparseable, branching chain, prismatic joints, missing
  /// tool link, missing inertia).
  static ArmModel FromUrdf(const std::string& text, const std::string& origin, const std::string& tool_link);

  int num_joints() const { return static_cast<int>(joints_.size()); }
  const std::vector<ArmJoint>& joints() const { return joints_; }
  /// links()[0] is the root (base) link; links()[i + 1] is the child of joint i.
  const std::vector<ArmLink>& links() const { return links_; }
  /// The tool frame in the last movable link's frame.
  const Eigen::Isometry3d& X_LastTool() const { return X_last_tool_; }

  /// Poses of the movable links in R, X_RL_i, for joint positions q (size num_joints()).
  std::vector<Eigen::Isometry3d> LinkPoses(const Eigen::VectorXd& q) const;

  /// The tool pose in R.
  Eigen::Isometry3d ToolPose(const Eigen::VectorXd& q) const;

  /// Geometric Jacobian of the tool frame in R: rows 0–2 the linear velocity of its origin,
  /// rows 3–5 its angular velocity, per unit joint velocity.
  Eigen::Matrix<double, 6, Eigen::Dynamic> ToolJacobian(const Eigen::VectorXd& q) const;

  /// Clamps q into the joint limits.
  Eigen::VectorXd Clamp(Eigen::VectorXd q) const;

  struct IkResult {
    Eigen::VectorXd q;
    double position_error_m = 0.0;
    double axis_error_rad = 0.0;
    int iterations = 0;
    bool converged = false;
  };

  /// Damped least squares for a tool position and tool z axis (rotation about that axis is
  /// free), in R, from q_start, within joint limits. Converged: position within
  /// tolerance_m and axis within 1e-3 rad.
  IkResult SolveTool(const Eigen::Vector3d& p_RTool, const Eigen::Vector3d& z_RTool,
                     const Eigen::VectorXd& q_start, int max_iterations = 100,
                     double tolerance_m = 1e-5) const;

 private:
  std::vector<ArmJoint> joints_;
  std::vector<ArmLink> links_;
  Eigen::Isometry3d X_last_tool_ = Eigen::Isometry3d::Identity();
};

}  // namespace cleanarena::sim
