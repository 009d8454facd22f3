cleanarena_add_library(cleanarena_core
  SOURCES allocator.cc atomic_file.cc cell_grid.cc env.cc log.cc rng.cc scenario.cc scenario_family.cc scene.cc
          spec.cc
  DEPS cleanarena_scenario_proto)
# Where `--scenario NAME` looks when NAME is not a path (overridable by CLEANARENA_SCENARIO_DIR).
target_compile_definitions(cleanarena_core PRIVATE
  CLEANARENA_SOURCE_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/scenarios"
  CLEANARENA_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}")
