
cleanarena_add_library(cleanarena_robot
  SOURCES tool_path.cc cleaning_motion.cc
  DEPS cleanarena_core Eigen3::Eigen)
