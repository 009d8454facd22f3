# Fuzz targets (fuzz/README in each source's header). With CLEANARENA_FUZZ (clang): libFuzzer
# binaries; always: a replay binary that runs the corpus as a test.
#
# cleanarena_fuzz_target(NAME LIBS lib... [SEEDS dir...] [WORKDIR dir]): NAME_fuzzer.cc as
# NAME_fuzz_replay (the test fuzz.NAME_replay over fuzz/corpus/NAME and SEEDS) and, with
# CLEANARENA_FUZZ, as the libFuzzer binary NAME_fuzzer.
function(cleanarena_fuzz_target name)
  cmake_parse_arguments(F "" "WORKDIR" "LIBS;SEEDS" ${ARGN})
  add_executable(${name}_fuzz_replay ${name}_fuzzer.cc replay_main.cc)
  target_link_libraries(${name}_fuzz_replay PRIVATE ${F_LIBS} cleanarena_warnings)
  if(CLEANARENA_BUILD_TESTS)
    add_test(NAME fuzz.${name}_replay COMMAND ${name}_fuzz_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${F_SEEDS})
    if(F_WORKDIR)
      set_tests_properties(fuzz.${name}_replay PROPERTIES WORKING_DIRECTORY ${F_WORKDIR})
    endif()
  endif()
  if(CLEANARENA_FUZZ)
    add_executable(${name}_fuzzer ${name}_fuzzer.cc)
    target_compile_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
    target_link_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
    target_link_libraries(${name}_fuzzer PRIVATE ${F_LIBS})
  endif()
endfunction()

# scenario text and bytes, through validation and a GridEnv episode's first steps
cleanarena_fuzz_target(scenario LIBS cleanarena_grid_env SEEDS ${PROJECT_SOURCE_DIR}/scenarios)
# scenario families: parsed, validated, drawn
cleanarena_fuzz_target(family LIBS cleanarena_core SEEDS ${PROJECT_SOURCE_DIR}/scenarios/families)
# recording files (HDF5): opened and every demo read
cleanarena_fuzz_target(recording LIBS cleanarena_record)
# frames from a RobotDriver through CleaningEnv's perception (the env on a robot that shows them)
cleanarena_fuzz_target(frame LIBS cleanarena_cleaning_env cleanarena_driver)
# a tournament's episodes.jsonl, resumed
cleanarena_fuzz_target(resume LIBS cleanarena_apps)
# EnvService requests, through a gRPC server in the process
cleanarena_fuzz_target(env_service LIBS cleanarena_server WORKDIR ${PROJECT_SOURCE_DIR})

# the frame target's seeds, rendered by the simulator: a tool run by hand, not part of every
# build (ninja -C build make_frame_corpus && build/bin/make_frame_corpus fuzz/corpus/frame)
add_executable(make_frame_corpus EXCLUDE_FROM_ALL make_frame_corpus.cc)
target_link_libraries(make_frame_corpus PRIVATE cleanarena_driver cleanarena_sim cleanarena_warnings)
