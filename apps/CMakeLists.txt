find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)

cleanarena_add_library(cleanarena_report
  SOURCES report.cc
  DEPS cleanarena_agents nlohmann_json::nlohmann_json)

add_executable(cleanarena main.cc)
target_link_libraries(cleanarena PRIVATE
  cleanarena_report cleanarena_grid_env cleanarena_sim cleanarena_agents CLI11::CLI11 cleanarena_warnings)
