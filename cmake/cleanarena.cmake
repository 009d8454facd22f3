# Shared build settings and helpers for every cleanarena target.

add_library(cleanarena_warnings INTERFACE)
target_compile_options(cleanarena_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
  $<$<BOOL:${CLEANARENA_WERROR}>:-Werror>)

if(CLEANARENA_FUZZ)
  # coverage for libFuzzer in every library, none in the third-party functions it does not
  # explore (fuzz/coverage-ignorelist.txt). The compiler reads a copy named by the list's hash:
  # ninja and ccache hash the options, not the files they name, so an edited list is a new
  # option and rebuilds (a -D of the hash would not: ccache's preprocessor mode drops it)
  set(_ignorelist ${PROJECT_SOURCE_DIR}/fuzz/coverage-ignorelist.txt)
  file(MD5 ${_ignorelist} _ignorelist_md5)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_ignorelist})
  configure_file(${_ignorelist} ${CMAKE_BINARY_DIR}/coverage-ignorelist-${_ignorelist_md5}.txt COPYONLY)
  add_compile_options(-fsanitize=fuzzer-no-link
                      -fsanitize-coverage-ignorelist=${CMAKE_BINARY_DIR}/coverage-ignorelist-${_ignorelist_md5}.txt)
endif()
if(CLEANARENA_SANITIZE)
  string(REPLACE ";" "," _sanitizers "${CLEANARENA_SANITIZE}")
  add_compile_options(-fsanitize=${_sanitizers} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${_sanitizers})
endif()

# cleanarena_add_library(name SOURCES ... DEPS ...): one library per component.
function(cleanarena_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE cleanarena_warnings ${ARG_PRIVATE_DEPS})
endfunction()

# cleanarena_add_test(name SOURCES ... DEPS ...): a GoogleTest binary registered with ctest,
# test by test, run with the project's test main (which fails tests on unexpected warnings).
function(cleanarena_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} cleanarena_test_main cleanarena_warnings)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 120)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 NO_PRETTY_VALUES PROPERTIES TIMEOUT ${ARG_TIMEOUT})
endfunction()

# cleanarena_add_benchmark(name SOURCES ... DEPS ...): a Google Benchmark binary in build/bench.
function(cleanarena_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark cleanarena_warnings)
endfunction()
