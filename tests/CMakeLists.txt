include(GoogleTest)

# The test main: installs a log sink that fails the running test on any warning or error
# that the test did not announce with ExpectLog.
add_library(cleanarena_test_main STATIC test_main.cc)
target_include_directories(cleanarena_test_main PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cleanarena_test_main PUBLIC GTest::gtest GTest::gmock cleanarena_core)

cleanarena_add_test(core_test
  SOURCES env/core/rng_test.cc env/core/cell_grid_test.cc env/core/scenario_test.cc env/core/scenario_family_test.cc
          env/core/atomic_file_test.cc env/core/spec_test.cc
  DEPS cleanarena_core)
cleanarena_add_test(model_test
  SOURCES env/model/transition_counts_test.cc env/model/reward_test.cc
  DEPS cleanarena_model)
cleanarena_add_test(grid_env_test
  SOURCES env/grid_env_test.cc env/core/env_test.cc
  DEPS cleanarena_grid_env cleanarena_agents)
cleanarena_add_test(agents_test
  SOURCES agents/random_agent_test.cc agents/episode_test.cc agents/learners_test.cc agents/dirt_belief_test.cc agents/generated_tables_test.cc
          agents/stats_test.cc
  DEPS cleanarena_agents cleanarena_grid_env)

# scripts/setup against stand-ins for dpkg-query, apt-get, id and sudo (a fresh machine's case).
add_test(NAME scripts.setup COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/setup_test.sh)
add_test(NAME scripts.drive COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/drive_test.sh $<TARGET_FILE:cleanarena>)
set_tests_properties(scripts.drive PROPERTIES TIMEOUT 300)
add_test(NAME scripts.record_replay COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/record_replay_test.sh $<TARGET_FILE:cleanarena>)
set_tests_properties(scripts.record_replay PROPERTIES TIMEOUT 300 PASS_REGULAR_EXPRESSION "record_replay_test: passed")
add_test(NAME scripts.serve_signals COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/serve_signals_test.sh $<TARGET_FILE:cleanarena>)
set_tests_properties(scripts.serve_signals PROPERTIES TIMEOUT 300)
set_tests_properties(scripts.setup PROPERTIES PASS_REGULAR_EXPRESSION "setup_test: [0-9]+ passed, 0 failed")

# The command-line tool, end to end. cleanarena_cli_test(NAME STATUS REGEX ARGS...): the tool
# run with ARGS must exit with STATUS and print something matching the extended REGEX.
set(CLEANARENA_EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/scripts/expect.sh)
function(cleanarena_cli_test name status regex)
  add_test(NAME cli.${name} COMMAND bash ${CLEANARENA_EXPECT} ${status} ${regex} $<TARGET_FILE:cleanarena> ${ARGN})
endfunction()

cleanarena_cli_test(demo 0 "report: .*summary.json"
  demo --seeds 1 --max-actions 15 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_demo)
cleanarena_cli_test(tournament_bad_agent 2 "agent = psychic: must be one of transition-learner"
  tournament --agents psychic --fidelity grid --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad)
cleanarena_cli_test(tournament_bad_agent_alpha 2 "--agent-alpha: Value 1.5 not in range 0(\\.0+)? to 1"
  tournament --agent-alpha 1.5 --fidelity grid --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad)
cleanarena_cli_test(tournament_bad_remote 2 "--remote: \"example.org:50051\" in a list must be ip:port"
  tournament --fidelity grid --remote 127.0.0.1:50051,example.org:50051 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad_remote)
cleanarena_cli_test(tournament_bad_probs_encoding 2 "--probs-encoding: int4 not in \\{float32,float16,uint8\\}"
  tournament --fidelity grid --remote 127.0.0.1:50051 --probs-encoding int4 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad_enc)
cleanarena_cli_test(tournament_probs_encoding_needs_remote 2 "--probs-encoding uint8: applies to --remote envs only"
  tournament --fidelity grid --probs-encoding uint8 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad_enc)
cleanarena_cli_test(serve_bad_tls 2 "--tls-cert = /nonexistent.pem: cannot read it: No such file or directory"
  serve --address 127.0.0.1:0 --tls-cert /nonexistent.pem --tls-key /nonexistent.key)
# every shipped scenario listed with its description
cleanarena_cli_test(scenarios 0 "paper-env-1 +White table.*\\(paper env. 1\\)"
  scenarios)
cleanarena_cli_test(scenarios_lists_env2 0 "paper-env-2 +White/red blanket"
  scenarios)
cleanarena_cli_test(scenarios_check_good 0 "paper-env-1: ok \\(paper-env-1, 15 x 9 cells, k = 3\\)"
  scenarios --check paper-env-1)
# generated tables: written where asked, named by their seed
cleanarena_cli_test(scenarios_generate 0 "cli_generated/paper-env-1-gen-5.textproto"
  scenarios --generate 2 --seed-base 4 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_generated)
# families: listed beside the scenarios with their splits; a family's scenarios written by seed
cleanarena_cli_test(scenarios_lists_families 0 "paper-tables +Paper-like.*train seeds 0-799, test seeds 800-999"
  scenarios)
cleanarena_cli_test(scenarios_family_seed 0 "cli_family/paper-tables-801.textproto"
  scenarios --family paper-tables --seed 800,801 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_family)
cleanarena_cli_test(scenarios_family_split 0 "cli_family/paper-tables-1.textproto"
  scenarios --family paper-tables --split train --generate 2 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_family)
cleanarena_cli_test(scenarios_family_bad_seed 2 "seed = 1000: must be in \\[0, 1000\\)"
  scenarios --family paper-tables --seed 1000 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_family)
cleanarena_cli_test(tournament_family_too_many 2 "--family-scenarios = 201: must be in \\[1, 200\\] \\(the test split of paper-tables\\)"
  tournament --family paper-tables --family-scenarios 201 --fidelity grid --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad)
cleanarena_cli_test(tournament_noise_needs_grid 2 "--observation-noise: applies to --fidelity grid only"
  tournament --observation-noise 0.05 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad)
# the three dirtiest cells (the default): most of their beans are removed, and the dirt falls
cleanarena_cli_test(sim_clean 0 "removed [1-9][0-9] of 50 debris. dirt fraction [0-9]?[0-9]\\.[0-9]%"
  sim-clean --scenario paper-env-2)
# cells without debris: nothing is removed
cleanarena_cli_test(sim_clean_empty_cells 0 "removed 0 of 50 debris. dirt fraction 100.0%"
  sim-clean --scenario paper-env-2 --cells 40,41)
cleanarena_cli_test(sim_clean_bad_cell 2 "--cells: 500 is not in \\[0, 134\\]"
  sim-clean --cells 500)
cleanarena_cli_test(bad_flag 2 "--seeds: Value 0 not in range 1 to 1000"
  demo --seeds 0)
cleanarena_cli_test(unknown_flag 2 "The following arguments were not expected: .*--sedes"
  demo --sedes 3)
cleanarena_cli_test(help 0 "Usage: .*cleanarena"
  --help)
cleanarena_cli_test(bad_scenario 1 "grid.rows = 0: must be in \\[1, 200\\]"
  scenarios --check ${CMAKE_CURRENT_SOURCE_DIR}/data/bad_rows.textproto)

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
  DEPS cleanarena_perception cleanarena_sim cleanarena_sim_env cleanarena_apps
  TIMEOUT 300)
cleanarena_add_test(robot_seam_test
  SOURCES env/robot_seam_test.cc
  DEPS cleanarena_cleaning_env cleanarena_sim cleanarena_agents
  TIMEOUT 300)
cleanarena_add_test(driver_test
  SOURCES driver/driver_test.cc
  DEPS cleanarena_sim_driver cleanarena_sim_env cleanarena_agents
  TIMEOUT 300)
cleanarena_add_test(apps_test
  SOURCES apps/tournament_test.cc apps/png_test.cc apps/video_test.cc apps/process_test.cc
  DEPS cleanarena_apps cleanarena_sim_env cleanarena_record
  TIMEOUT 300)
# the video test decodes what it wrote with OpenCV's videoio (and leaves a PNG of the last frame)
find_package(OpenCV REQUIRED COMPONENTS core imgproc videoio imgcodecs)
target_include_directories(apps_test SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(apps_test PRIVATE ${OpenCV_LIBS})
cleanarena_add_test(record_test
  SOURCES record/recording_test.cc
  DEPS cleanarena_record cleanarena_grid_env cleanarena_sim_env cleanarena_agents
  TIMEOUT 300)
cleanarena_add_test(server_test
  SOURCES server/env_server_test.cc server/work_pool_test.cc server/probs_encoding_test.cc server/isolation_test.cc
  DEPS cleanarena_server cleanarena_agents cleanarena_record)
# the isolation tests start physics workers: the cleanarena binary re-executed
target_compile_definitions(server_test PRIVATE CLEANARENA_BINARY="$<TARGET_FILE:cleanarena>")
add_dependencies(server_test cleanarena)
