add_subdirectory(core)
add_subdirectory(model)
add_subdirectory(robot)
add_subdirectory(render)
add_subdirectory(perception)
add_subdirectory(sim)

cleanarena_add_library(cleanarena_grid_env
  SOURCES grid_env.cc
  DEPS cleanarena_core cleanarena_model)

cleanarena_add_library(cleanarena_cleaning_env
  SOURCES cleaning_env.cc
  DEPS cleanarena_core cleanarena_model cleanarena_sim cleanarena_perception cleanarena_robot)
