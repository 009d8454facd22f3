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

# The gRPC services.

add_custom_command(
  OUTPUT ${_gen}/cleanarena/v1/env_service.pb.cc ${_gen}/cleanarena/v1/env_service.pb.h
         ${_gen}/cleanarena/v1/env_service.grpc.pb.cc ${_gen}/cleanarena/v1/env_service.grpc.pb.h
  COMMAND protobuf::protoc --cpp_out=${_gen} --grpc_out=${_gen}
          --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
          -I ${_src} ${_src}/cleanarena/v1/env_service.proto
  DEPENDS ${_src}/cleanarena/v1/env_service.proto ${_src}/cleanarena/v1/scenario.proto protobuf::protoc
  COMMENT "protoc env_service.proto (gRPC)")
add_library(cleanarena_env_service_proto
  ${_gen}/cleanarena/v1/env_service.pb.cc ${_gen}/cleanarena/v1/env_service.grpc.pb.cc)
target_include_directories(cleanarena_env_service_proto SYSTEM PUBLIC ${_gen})
target_link_libraries(cleanarena_env_service_proto PUBLIC cleanarena_scenario_proto gRPC::grpc++)

add_custom_command(
  OUTPUT ${_gen}/cleanarena/v1/robot_driver.pb.cc ${_gen}/cleanarena/v1/robot_driver.pb.h
         ${_gen}/cleanarena/v1/robot_driver.grpc.pb.cc ${_gen}/cleanarena/v1/robot_driver.grpc.pb.h
  COMMAND protobuf::protoc --cpp_out=${_gen} --grpc_out=${_gen}
          --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
          -I ${_src} ${_src}/cleanarena/v1/robot_driver.proto
  DEPENDS ${_src}/cleanarena/v1/robot_driver.proto protobuf::protoc
  COMMENT "protoc robot_driver.proto (gRPC)")
add_library(cleanarena_robot_driver_proto
  ${_gen}/cleanarena/v1/robot_driver.pb.cc ${_gen}/cleanarena/v1/robot_driver.grpc.pb.cc)
target_include_directories(cleanarena_robot_driver_proto SYSTEM PUBLIC ${_gen})
target_link_libraries(cleanarena_robot_driver_proto PUBLIC gRPC::grpc++)

# Python stubs for the client (python/cleanarena), generated into build/python.
set(_py ${CMAKE_BINARY_DIR}/python/cleanarena/v1)
add_custom_command(
  OUTPUT ${_py}/scenario_pb2.py ${_py}/env_service_pb2.py ${_py}/env_service_pb2_grpc.py
         ${_py}/robot_driver_pb2.py ${_py}/robot_driver_pb2_grpc.py
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_py}
  COMMAND protobuf::protoc --python_out=${CMAKE_BINARY_DIR}/python --grpc_out=${CMAKE_BINARY_DIR}/python
          --plugin=protoc-gen-grpc=/usr/bin/grpc_python_plugin
          -I ${_src} ${_src}/cleanarena/v1/scenario.proto ${_src}/cleanarena/v1/env_service.proto
          ${_src}/cleanarena/v1/robot_driver.proto
  COMMAND ${CMAKE_COMMAND} -E touch ${_py}/__init__.py
  DEPENDS ${_src}/cleanarena/v1/env_service.proto ${_src}/cleanarena/v1/scenario.proto
          ${_src}/cleanarena/v1/robot_driver.proto protobuf::protoc
  COMMENT "protoc Python stubs")
add_custom_target(cleanarena_python_stubs ALL DEPENDS ${_py}/env_service_pb2_grpc.py)
