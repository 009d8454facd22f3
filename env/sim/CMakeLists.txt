find_package(PkgConfig REQUIRED)
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet)
pkg_check_modules(URDFDOM REQUIRED IMPORTED_TARGET urdfdom)

cleanarena_add_library(cleanarena_sim
  SOURCES arm_model.cc sim_world.cc sim_robot.cc
  DEPS cleanarena_core cleanarena_robot cleanarena_render Eigen3::Eigen
  PRIVATE_DEPS PkgConfig::BULLET PkgConfig::URDFDOM)

cleanarena_add_library(cleanarena_sim_env
  SOURCES sim_env.cc
  DEPS cleanarena_cleaning_env cleanarena_sim)
