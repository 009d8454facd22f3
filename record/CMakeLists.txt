# Episode records in robomimic's HDF5 layout and their verified replay (docs/recording.md).
# Depends on agents (the StepSink seam) and env/core, and on Debian's libhdf5 (C API).
# pkg-config, not FindHDF5 (which needs the C language enabled to probe its compiler wrapper)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HDF5 REQUIRED IMPORTED_TARGET hdf5)
find_package(nlohmann_json CONFIG REQUIRED)
cleanarena_add_library(cleanarena_record
  SOURCES hdf5.cc recording.cc replay.cc
  DEPS cleanarena_agents cleanarena_core
  PRIVATE_DEPS PkgConfig::HDF5 nlohmann_json::nlohmann_json)
