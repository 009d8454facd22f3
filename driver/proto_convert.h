#pragma once

/// Conversions between the RobotDriver messages and the robot seam's types, with the checks a
/// reply from outside the process gets (finite numbers, consistent sizes).

#include <Eigen/Geometry>
#include <string>

#include "cleanarena/v1/robot_driver.pb.h"
#include "env/robot/rgbd_frame.h"
#include "env/robot/robot.h"
#include "env/robot/tool_path.h"

namespace cleanarena::driver {

void ToProto(const Eigen::Vector3d& v, v1::Vec3* out);
void ToProto(const Eigen::Isometry3d& X, v1::Pose* out);
Eigen::Vector3d FromProto(const v1::Vec3& v);
/// Throws nothing; a non-unit or non-finite quaternion gives a non-finite pose (callers check).
Eigen::Isometry3d FromProto(const v1::Pose& p);

void ToProto(const robot::CameraIntrinsics& c, v1::CameraIntrinsics* out);
robot::CameraIntrinsics FromProto(const v1::CameraIntrinsics& c);

/// "" when the pose is finite with a unit quaternion (1e-6), else what is wrong, naming `field`.
std::string CheckPose(const v1::Pose& p, const std::string& field);

void ToProto(const robot::Waypoint& w, v1::Waypoint* out);
robot::Waypoint FromProto(const v1::Waypoint& w);

class SharedFrameReader;

/// An RgbdFrame into a Frame message (little-endian float32 depth); without its pixels (rgb
/// and depth left empty) when they travel through shared memory.
void ToProto(const robot::RgbdFrame& f, v1::Frame* out, bool with_pixels = true);
/// A Frame message into an RgbdFrame: "" on success, else what is wrong (sizes, non-finite
/// intrinsics or pose), naming the field and its value. A frame whose pixels are in shared
/// memory (shared_sequence set) reads them from `shared`, and is refused without one.
std::string FromProto(const v1::Frame& m, robot::RgbdFrame& f, const SharedFrameReader* shared = nullptr);

/// Evaluation-only ground truth (a simulated driver's) into its message, and back: "" on
/// success, else what is wrong (a non-finite or negative number, a fraction outside [0, 1]).
void ToProto(const robot::EvalTruth& t, v1::EvalTruthReply* out);
std::string FromProto(const v1::EvalTruthReply& m, robot::EvalTruth& t);

robot::ExecStatus::Code FromProto(v1::PathCode code);
v1::PathCode ToProto(robot::ExecStatus::Code code);

}  // namespace cleanarena::driver
