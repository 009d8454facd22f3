# Every benchmark pairs what we measure ("<name>/ours") with its floor ("<name>/floor") in the
# same binary run; scripts/bench_summary.py turns the pairs into build/bench/summary.json.
cleanarena_add_benchmark(bench_grid_env SOURCES grid_env_bench.cc DEPS cleanarena_grid_env)
find_package(PkgConfig REQUIRED)
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet)
cleanarena_add_benchmark(bench_sim SOURCES sim_bench.cc DEPS cleanarena_sim PkgConfig::BULLET)
find_package(OpenCV REQUIRED COMPONENTS core imgproc ml)
cleanarena_add_benchmark(bench_render SOURCES render_bench.cc
  DEPS cleanarena_sim cleanarena_perception cleanarena_render ${OpenCV_LIBS})
target_include_directories(bench_render SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
cleanarena_add_benchmark(bench_cleaning_env SOURCES cleaning_env_bench.cc
  DEPS cleanarena_sim_env cleanarena_sim cleanarena_perception cleanarena_agents)
# the floor of the serving benchmarks: a bare gRPC echo service
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/benchmarks/echo.pb.cc ${CMAKE_CURRENT_BINARY_DIR}/benchmarks/echo.grpc.pb.cc
  COMMAND protobuf::protoc --cpp_out=${CMAKE_CURRENT_BINARY_DIR} --grpc_out=${CMAKE_CURRENT_BINARY_DIR}
          --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin> -I ${PROJECT_SOURCE_DIR}
          ${PROJECT_SOURCE_DIR}/benchmarks/echo.proto
  DEPENDS echo.proto protobuf::protoc)
cleanarena_add_benchmark(bench_grpc
  SOURCES grpc_bench.cc ${CMAKE_CURRENT_BINARY_DIR}/benchmarks/echo.pb.cc ${CMAKE_CURRENT_BINARY_DIR}/benchmarks/echo.grpc.pb.cc
  DEPS cleanarena_server cleanarena_grid_env)
target_include_directories(bench_grpc SYSTEM PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
cleanarena_add_benchmark(bench_driver SOURCES driver_bench.cc
  DEPS cleanarena_sim_driver cleanarena_sim_env)
cleanarena_add_benchmark(bench_record SOURCES record_bench.cc
  DEPS cleanarena_record cleanarena_grid_env cleanarena_sim_env cleanarena_agents)
cleanarena_add_benchmark(bench_isolation SOURCES isolation_bench.cc DEPS cleanarena_server cleanarena_sim_env)
target_compile_definitions(bench_isolation PRIVATE CLEANARENA_BINARY="$<TARGET_FILE:cleanarena>")
add_dependencies(bench_isolation cleanarena)
