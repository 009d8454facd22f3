find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc videoio)
find_package(ZLIB REQUIRED)

# The commands' implementations, as a library so that tests can run them in-process.
cleanarena_add_library(cleanarena_apps
  SOURCES png.cc report.cc perceive.cc process.cc tournament_report.cc robot_commands.cc video.cc html_report.cc
  DEPS cleanarena_agents cleanarena_sim cleanarena_perception cleanarena_sim_env cleanarena_grid_env
       cleanarena_server cleanarena_driver cleanarena_sim_driver cleanarena_record
       nlohmann_json::nlohmann_json
  PRIVATE_DEPS ${OpenCV_LIBS} ZLIB::ZLIB)
target_include_directories(cleanarena_apps SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

add_executable(cleanarena main.cc)
target_compile_definitions(cleanarena PRIVATE CLEANARENA_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/python/plot_report.py")
target_link_libraries(cleanarena PRIVATE
  cleanarena_apps cleanarena_grid_env cleanarena_sim cleanarena_agents cleanarena_server CLI11::CLI11 cleanarena_warnings)
