include(GoogleTest)

# The test main: installs a log sink that fails the running test on any warning or error
# that the test did not announce with ExpectLog.
add_library(cleanarena_test_main STATIC test_main.cc)
target_include_directories(cleanarena_test_main PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cleanarena_test_main PUBLIC GTest::gtest GTest::gmock cleanarena_core)

cleanarena_add_test(core_test
  SOURCES env/core/rng_test.cc env/core/cell_grid_test.cc env/core/scenario_test.cc
          env/core/atomic_file_test.cc env/core/spec_test.cc
  DEPS cleanarena_core)
cleanarena_add_test(model_test
  SOURCES env/model/transition_counts_test.cc env/model/reward_test.cc
  DEPS cleanarena_model)
cleanarena_add_test(grid_env_test
  SOURCES env/grid_env_test.cc env/core/env_test.cc
  DEPS cleanarena_grid_env cleanarena_agents)
cleanarena_add_test(agents_test
  SOURCES agents/random_agent_test.cc agents/episode_test.cc agents/learners_test.cc
  DEPS cleanarena_agents cleanarena_grid_env)

# scripts/setup against stand-ins for dpkg-query, apt-get, id and sudo (a fresh machine's case).
add_test(NAME scripts.setup COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/setup_test.sh)
set_tests_properties(scripts.setup PROPERTIES PASS_REGULAR_EXPRESSION "setup_test: [0-9]+ passed, 0 failed")

# The command-line tool, end to end.
add_test(NAME cli.demo
  COMMAND $<TARGET_FILE:cleanarena> demo --seeds 1 --max-actions 15 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_demo)
set_tests_properties(cli.demo PROPERTIES PASS_REGULAR_EXPRESSION "report: .*summary.json")
add_test(NAME cli.tournament_bad_agent
  COMMAND $<TARGET_FILE:cleanarena> tournament --agents psychic --fidelity grid --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad)
set_tests_properties(cli.tournament_bad_agent PROPERTIES
  PASS_REGULAR_EXPRESSION "agent = psychic: must be one of transition-learner")
add_test(NAME cli.tournament_bad_remote
  COMMAND $<TARGET_FILE:cleanarena> tournament --fidelity grid --remote 127.0.0.1:50051,example.org:50051
          --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad_remote)
set_tests_properties(cli.tournament_bad_remote PROPERTIES
  PASS_REGULAR_EXPRESSION "--remote: \"example.org:50051\" in a list must be ip:port")
add_test(NAME cli.serve_bad_tls COMMAND $<TARGET_FILE:cleanarena> serve --address 127.0.0.1:0 --tls-cert /nonexistent.pem --tls-key /nonexistent.key)
set_tests_properties(cli.serve_bad_tls PROPERTIES
  PASS_REGULAR_EXPRESSION "--tls-cert = /nonexistent.pem: cannot read it: No such file or directory")
add_test(NAME cli.scenarios COMMAND $<TARGET_FILE:cleanarena> scenarios)
add_test(NAME cli.sim_clean
  COMMAND $<TARGET_FILE:cleanarena> sim-clean --scenario paper-env-2 --cells 40,41)
set_tests_properties(cli.sim_clean PROPERTIES PASS_REGULAR_EXPRESSION "removed [0-9]+ of 50 debris")
add_test(NAME cli.sim_clean_bad_cell COMMAND $<TARGET_FILE:cleanarena> sim-clean --cells 500)
set_tests_properties(cli.sim_clean_bad_cell PROPERTIES
  PASS_REGULAR_EXPRESSION "--cells: 500 is not in \\[0, 134\\]")
add_test(NAME cli.bad_flag COMMAND $<TARGET_FILE:cleanarena> demo --seeds 0)
set_tests_properties(cli.bad_flag PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.bad_scenario
  COMMAND $<TARGET_FILE:cleanarena> scenarios --check ${CMAKE_CURRENT_SOURCE_DIR}/data/bad_rows.textproto)
set_tests_properties(cli.bad_scenario PROPERTIES
  PASS_REGULAR_EXPRESSION "grid.rows = 0: must be in \\[1, 200\\]")

cleanarena_add_test(robot_test
  SOURCES env/robot/cleaning_motion_test.cc
  DEPS cleanarena_robot)
cleanarena_add_test(sim_test
  SOURCES env/sim/arm_model_test.cc env/sim/sim_world_test.cc
  DEPS cleanarena_sim cleanarena_robot
  TIMEOUT 300)
cleanarena_add_test(render_test
  SOURCES env/render/scene_renderer_test.cc
  DEPS cleanarena_render cleanarena_sim)
cleanarena_add_test(perception_test
  SOURCES env/perception/perception_test.cc
  DEPS cleanarena_perception cleanarena_sim cleanarena_apps
  TIMEOUT 300)
cleanarena_add_test(apps_test
  SOURCES apps/tournament_test.cc
  DEPS cleanarena_apps cleanarena_cleaning_env
  TIMEOUT 300)
cleanarena_add_test(server_test
  SOURCES server/env_server_test.cc server/work_pool_test.cc
  DEPS cleanarena_server cleanarena_agents)
