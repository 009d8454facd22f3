cmake_minimum_required(VERSION 3.25)
project(cleanarena VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# Warnings as errors when CI is set in the environment (or when asked for explicitly).
if(DEFINED ENV{CI})
  set(_werror_default ON)
else()
  set(_werror_default OFF)
endif()
option(CLEANARENA_WERROR "Treat compiler warnings as errors" ${_werror_default})
set(CLEANARENA_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address;undefined")
option(CLEANARENA_BUILD_TESTS "Build the GoogleTest suites" ON)
option(CLEANARENA_BUILD_BENCHMARKS "Build the Google Benchmark suites" ON)
option(CLEANARENA_FUZZ "Build the libFuzzer targets (clang; scripts/dev fuzz)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
include(cmake/cleanarena.cmake)

find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)  # "Could NOT find c-ares" is harmless (docs/platform.md)
find_package(Threads REQUIRED)
find_package(Eigen3 CONFIG REQUIRED)

add_subdirectory(proto)
add_subdirectory(env)
add_subdirectory(agents)
add_subdirectory(driver)
add_subdirectory(server)
add_subdirectory(apps)

if(CLEANARENA_BUILD_TESTS)
  enable_testing()
  find_package(GTest CONFIG REQUIRED)
  add_subdirectory(tests)
endif()
add_subdirectory(fuzz)
add_subdirectory(tools)
if(CLEANARENA_BUILD_BENCHMARKS)
  find_package(benchmark CONFIG REQUIRED)
  add_subdirectory(benchmarks)
endif()

# `cmake --install` (the container image, Containerfile): the binary, and the data it reads at
# run time (scenarios, robot files) under share/cleanarena, which CLEANARENA_DATA_DIR names
install(TARGETS cleanarena RUNTIME DESTINATION bin)
install(DIRECTORY scenarios robots DESTINATION share/cleanarena)
