#include "env/sim/arm_model.h"

#include <urdf_parser/urdf_parser.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace cleanarena::sim {
namespace {

Eigen::Isometry3d ToIsometry(const urdf::Pose& pose) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  X.linear() = Eigen::Quaterniond(pose.rotation.w, pose.rotation.x, pose.rotation.y,
                                  pose.rotation.z).toRotationMatrix();
  return X;
}

// Adds the inertial and collisions of `link` (whose frame is X_TL in the target link's frame)
// to `target`.
void MergeInto(ArmLink& target, const urdf::Link& link, const Eigen::Isometry3d& X_TL,
               const std::string& path) {
  if (link.inertial) {
    const Eigen::Isometry3d X_LI = ToIsometry(link.inertial->origin);
    const Eigen::Matrix3d R_TI = (X_TL * X_LI).linear();
    const urdf::Inertial& in = *link.inertial;
    Eigen::Matrix3d I_I;
    I_I << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    const Eigen::Matrix3d I_T = R_TI * I_I * R_TI.transpose();
    const Eigen::Vector3d com = (X_TL * X_LI).translation();
    const double m_old = target.mass_kg, m_new = in.mass;
    if (m_new < 0) throw std::invalid_argument(path + ": link " + link.name + " has negative mass");
    const double m = m_old + m_new;
    if (m > 0) {
      const Eigen::Vector3d c = (m_old * target.p_LCom_L + m_new * com) / m;
      auto shift = [](double mass, const Eigen::Vector3d& d) {  // parallel axis
        return mass * (d.squaredNorm() * Eigen::Matrix3d::Identity() - d * d.transpose());
      };
      target.inertia_Com_L = target.inertia_Com_L + shift(m_old, target.p_LCom_L - c) + I_T +
                             shift(m_new, com - c);
      target.p_LCom_L = c;
      target.mass_kg = m;
    }
  }
  for (const auto& col : link.collision_array) {
    if (!col || !col->geometry) continue;
    CollisionPrimitive prim;
    prim.X_LS = X_TL * ToIsometry(col->origin);
    switch (col->geometry->type) {
      case urdf::Geometry::BOX: {
        const auto& b = static_cast<const urdf::Box&>(*col->geometry);
        prim.type = CollisionPrimitive::Type::kBox;
        prim.size = Eigen::Vector3d(b.dim.x, b.dim.y, b.dim.z);
        break;
      }
      case urdf::Geometry::CYLINDER: {
        const auto& c = static_cast<const urdf::Cylinder&>(*col->geometry);
        prim.type = CollisionPrimitive::Type::kCylinder;
        prim.size = Eigen::Vector3d(c.radius, c.radius, c.length);
        break;
      }
      case urdf::Geometry::SPHERE: {
        const auto& s = static_cast<const urdf::Sphere&>(*col->geometry);
        prim.type = CollisionPrimitive::Type::kSphere;
        prim.size = Eigen::Vector3d::Constant(s.radius);
        break;
      }
      default:
        throw std::invalid_argument(path + ": link " + link.name +
                                    ": only box, cylinder and sphere collisions are supported");
    }
    target.collisions.push_back(prim);
  }
}

}  // namespace

ArmModel ArmModel::FromUrdf(const std::string& text, const std::string& path, const std::string& tool_link) {
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(text);
  if (!model) throw std::invalid_argument("arm.urdf = " + path + ": not a valid URDF");
  const urdf::LinkConstSharedPtr root = model->getRoot();
  if (!root) throw std::invalid_argument("arm.urdf = " + path + ": no root link");

  ArmModel arm;
  arm.links_.push_back({root->name, 0.0, {}, {}, {}});
  MergeInto(arm.links_.back(), *root, Eigen::Isometry3d::Identity(), path);
  // walk the chain: X_cur is the current link's frame in the last movable (or root) link
  urdf::LinkConstSharedPtr link = root;
  Eigen::Isometry3d X_cur = Eigen::Isometry3d::Identity();
  bool found_tool = link->name == tool_link;
  while (!link->child_joints.empty()) {
    if (link->child_joints.size() > 1) {
      throw std::invalid_argument("arm.urdf = " + path + ": link " + link->name +
                                  " has several child joints; the arm must be a serial chain");
    }
    const urdf::Joint& joint = *link->child_joints.front();
    const urdf::LinkConstSharedPtr child = model->getLink(joint.child_link_name);
    const Eigen::Isometry3d X_PJ = ToIsometry(joint.parent_to_joint_origin_transform);
    if (joint.type == urdf::Joint::FIXED) {
      X_cur = X_cur * X_PJ;
      MergeInto(arm.links_.back(), *child, X_cur, path);
    } else if (joint.type == urdf::Joint::REVOLUTE || joint.type == urdf::Joint::CONTINUOUS) {
      if (found_tool) {
        throw std::invalid_argument("arm.urdf = " + path + ": joint " + joint.name +
                                    " moves links below the tool link " + tool_link);
      }
      ArmJoint j;
      j.name = joint.name;
      j.X_PJ = X_cur * X_PJ;
      j.axis_J = Eigen::Vector3d(joint.axis.x, joint.axis.y, joint.axis.z).normalized();
      if (joint.type == urdf::Joint::REVOLUTE && joint.limits) {
        j.lower_rad = joint.limits->lower;
        j.upper_rad = joint.limits->upper;
        j.max_velocity_radps = joint.limits->velocity;
        j.max_effort_nm = joint.limits->effort;
      } else {
        j.lower_rad = -M_PI;
        j.upper_rad = M_PI;
      }
      if (!(j.lower_rad < j.upper_rad)) {
        throw std::invalid_argument("arm.urdf = " + path + ": joint " + joint.name +
                                    " has an empty range [lower, upper]");
      }
      if (j.max_effort_nm <= 0) j.max_effort_nm = 100.0;
      if (j.max_velocity_radps <= 0) j.max_velocity_radps = 2.0;
      arm.joints_.push_back(j);
      arm.links_.push_back({child->name, 0.0, {}, {}, {}});
      X_cur = Eigen::Isometry3d::Identity();
      MergeInto(arm.links_.back(), *child, X_cur, path);
      if (arm.links_.back().mass_kg <= 0.0) {
        throw std::invalid_argument("arm.urdf = " + path + ": link " + child->name +
                                    " moves but has no mass (<inertial>)");
      }
    } else {
      throw std::invalid_argument("arm.urdf = " + path + ": joint " + joint.name +
                                  ": only revolute, continuous and fixed joints are supported");
    }
    link = child;
    if (link->name == tool_link) {
      found_tool = true;
      arm.X_last_tool_ = X_cur;
    }
  }
  if (!found_tool) {
    throw std::invalid_argument("arm.tool_link = " + tool_link + ": no such link at the end of " +
                                path);
  }
  if (arm.joints_.empty()) throw std::invalid_argument("arm.urdf = " + path + ": no movable joint");
  return arm;
}

std::vector<Eigen::Isometry3d> ArmModel::LinkPoses(const Eigen::VectorXd& q) const {
  std::vector<Eigen::Isometry3d> poses;
  poses.reserve(joints_.size());
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (size_t i = 0; i < joints_.size(); ++i) {
    const ArmJoint& j = joints_[i];
    X = X * j.X_PJ * Eigen::AngleAxisd(q[static_cast<Eigen::Index>(i)], j.axis_J);
    poses.push_back(X);
  }
  return poses;
}

Eigen::Isometry3d ArmModel::ToolPose(const Eigen::VectorXd& q) const {
  return LinkPoses(q).back() * X_last_tool_;
}

Eigen::Matrix<double, 6, Eigen::Dynamic> ArmModel::ToolJacobian(const Eigen::VectorXd& q) const {
  const std::vector<Eigen::Isometry3d> poses = LinkPoses(q);
  const Eigen::Vector3d p_tool = (poses.back() * X_last_tool_).translation();
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, num_joints());
  for (int i = 0; i < num_joints(); ++i) {
    const Eigen::Vector3d axis = poses[static_cast<size_t>(i)].linear() * joints_[static_cast<size_t>(i)].axis_J;
    const Eigen::Vector3d origin = poses[static_cast<size_t>(i)].translation();
    J.block<3, 1>(0, i) = axis.cross(p_tool - origin);
    J.block<3, 1>(3, i) = axis;
  }
  return J;
}

Eigen::VectorXd ArmModel::Clamp(Eigen::VectorXd q) const {
  for (int i = 0; i < num_joints(); ++i) {
    const ArmJoint& j = joints_[static_cast<size_t>(i)];
    q[i] = std::clamp(q[i], j.lower_rad, j.upper_rad);
  }
  return q;
}

ArmModel::IkResult ArmModel::SolveTool(const Eigen::Vector3d& p_RTool,
                                       const Eigen::Vector3d& z_RTool,
                                       const Eigen::VectorXd& q_start, int max_iterations,
                                       double tolerance_m) const {
  constexpr double kAngleScale = 0.1;  // metres per radian: weighs tilt errors against position
  constexpr double kDamping = 1e-3;
  const Eigen::Vector3d z_target = z_RTool.normalized();
  IkResult result;
  result.q = Clamp(q_start);
  for (result.iterations = 0;; ++result.iterations) {
    const Eigen::Isometry3d X = ToolPose(result.q);
    const Eigen::Vector3d z = X.linear().col(2);
    const Eigen::Vector3d e_p = p_RTool - X.translation();
    const Eigen::Vector3d e_w = z.cross(z_target);  // rotation that tilts z onto the target
    result.position_error_m = e_p.norm();
    result.axis_error_rad = std::atan2(e_w.norm(), z.dot(z_target));
    result.converged = result.position_error_m <= tolerance_m && result.axis_error_rad <= 1e-3;
    if (result.converged || result.iterations >= max_iterations) break;
    // task: position and tilt; rotation about the tool axis is free (projected out)
    const Eigen::Matrix<double, 6, Eigen::Dynamic> J = ToolJacobian(result.q);
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - z * z.transpose();
    Eigen::Matrix<double, 6, Eigen::Dynamic> A(6, num_joints());
    A.topRows<3>() = J.topRows<3>();
    A.bottomRows<3>() = kAngleScale * P * J.bottomRows<3>();
    Eigen::Matrix<double, 6, 1> e;
    e << e_p, kAngleScale * e_w;
    const Eigen::Matrix<double, 6, 6> AAt =
        A * A.transpose() + kDamping * kDamping * Eigen::Matrix<double, 6, 6>::Identity();
    const Eigen::VectorXd dq = A.transpose() * AAt.ldlt().solve(e);
    result.q = Clamp(result.q + dq);
  }
  return result;
}

}  // namespace cleanarena::sim
