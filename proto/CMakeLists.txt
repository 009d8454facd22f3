# Generated C++ for the scenario schema (protobuf only; the gRPC services get their own target).
set(_gen ${CMAKE_CURRENT_BINARY_DIR})
set(_src ${CMAKE_CURRENT_SOURCE_DIR})
add_custom_command(
  OUTPUT ${_gen}/cleanarena/v1/scenario.pb.cc ${_gen}/cleanarena/v1/scenario.pb.h
  COMMAND protobuf::protoc --cpp_out=${_gen} -I ${_src} ${_src}/cleanarena/v1/scenario.proto
  DEPENDS ${_src}/cleanarena/v1/scenario.proto protobuf::protoc
  COMMENT "protoc scenario.proto")
add_library(cleanarena_scenario_proto ${_gen}/cleanarena/v1/scenario.pb.cc)
target_include_directories(cleanarena_scenario_proto SYSTEM PUBLIC ${_gen})
target_link_libraries(cleanarena_scenario_proto PUBLIC protobuf::libprotobuf)
