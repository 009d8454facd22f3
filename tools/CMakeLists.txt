# Study tools: privileged measurements run by hand (their output goes into docs and issue
# notes), built with everything so that they keep compiling.
add_executable(belief_calibration belief_calibration.cc)
target_link_libraries(belief_calibration PRIVATE cleanarena_agents cleanarena_grid_env cleanarena_warnings)
if(CLEANARENA_BUILD_TESTS)
  # a smoke run: it runs, reaches the 5 % moment, and prints its table
  add_test(NAME tools.belief_calibration COMMAND belief_calibration paper-env-1 --seeds 3)
  set_tests_properties(tools.belief_calibration PROPERTIES
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PASS_REGULAR_EXPRESSION "pooled over other tables")
endif()

add_executable(belief_trace belief_trace.cc)
target_link_libraries(belief_trace PRIVATE cleanarena_agents cleanarena_grid_env cleanarena_sim_env cleanarena_warnings)
if(CLEANARENA_BUILD_TESTS)
  # a smoke run: a short GridEnv episode, traced step by step
  add_test(NAME tools.belief_trace COMMAND belief_trace paper-env-1 3 --fidelity grid --actions 5)
  set_tests_properties(tools.belief_trace PROPERTIES
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PASS_REGULAR_EXPRESSION "t=4 act=[0-9]+ truth=")
  add_test(NAME tools.belief_trace_bad_flag COMMAND belief_trace paper-env-1 3 --mode sideways)
  set_tests_properties(tools.belief_trace_bad_flag PROPERTIES
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PASS_REGULAR_EXPRESSION "--mode sideways: must be retract or occluded")
endif()
