# Fuzz targets (fuzz/README in each source's header). With CLEANARENA_FUZZ (clang): libFuzzer
# binaries; always: a replay binary that runs the corpus as a test.
add_executable(scenario_fuzz_replay scenario_fuzzer.cc replay_main.cc)
target_link_libraries(scenario_fuzz_replay PRIVATE cleanarena_grid_env cleanarena_warnings)
if(CLEANARENA_BUILD_TESTS)
  add_test(NAME fuzz.scenario_replay
           COMMAND scenario_fuzz_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/scenario ${PROJECT_SOURCE_DIR}/scenarios)
endif()
if(CLEANARENA_FUZZ)
  add_executable(scenario_fuzzer scenario_fuzzer.cc)
  target_compile_options(scenario_fuzzer PRIVATE -fsanitize=fuzzer)
  target_link_options(scenario_fuzzer PRIVATE -fsanitize=fuzzer)
  target_link_libraries(scenario_fuzzer PRIVATE cleanarena_grid_env)
endif()
