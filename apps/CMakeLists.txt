find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)

cleanarena_add_library(cleanarena_report
  SOURCES report.cc
  DEPS cleanarena_agents nlohmann_json::nlohmann_json)

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
add_executable(cleanarena main.cc perceive.cc)
target_include_directories(cleanarena SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(cleanarena PRIVATE
  cleanarena_report cleanarena_grid_env cleanarena_sim cleanarena_perception cleanarena_agents
  CLI11::CLI11 ${OpenCV_LIBS} cleanarena_warnings)
