add_subdirectory(core)
add_subdirectory(model)
add_subdirectory(robot)
add_subdirectory(render)
add_subdirectory(perception)
add_subdirectory(sim)

cleanarena_add_library(cleanarena_grid_env
  SOURCES grid_env.cc
  DEPS cleanarena_core cleanarena_model)

# CleaningEnv knows robots only through the Robot seam: it must not link the simulator
# (docs/architecture.md#the-seams); env/sim's cleanarena_sim_env puts it on a SimRobot.
cleanarena_add_library(cleanarena_cleaning_env
  SOURCES cleaning_env.cc
  DEPS cleanarena_core cleanarena_model cleanarena_perception cleanarena_robot)
