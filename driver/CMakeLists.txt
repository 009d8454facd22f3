# Real-robot execution: the RobotDriver client (RemoteRobot, with its safety layer and command
# log) and the simulated driver that proves it (docs/robot-driver.md).
find_package(nlohmann_json CONFIG REQUIRED)

cleanarena_add_library(cleanarena_driver
  SOURCES safety_limits.cc command_log.cc proto_convert.cc remote_robot.cc shared_frames.cc
  DEPS cleanarena_robot_driver_proto cleanarena_robot cleanarena_core nlohmann_json::nlohmann_json Eigen3::Eigen)

cleanarena_add_library(cleanarena_sim_driver
  SOURCES sim_driver.cc
  DEPS cleanarena_driver cleanarena_sim)
