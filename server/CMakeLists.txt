cleanarena_add_library(cleanarena_server
  SOURCES admission.cc env_server.cc probs_encoding.cc remote_env.cc serve.cc session_worker.cc work_pool.cc
  DEPS cleanarena_env_service_proto cleanarena_grid_env cleanarena_sim_env cleanarena_driver cleanarena_record ${CMAKE_DL_LIBS})
# loaded at run time by `serve --reflection` (see serve.cc), never linked
target_compile_definitions(cleanarena_server PRIVATE
  CLEANARENA_GRPC_REFLECTION_LIBRARY="$<TARGET_SONAME_FILE_NAME:gRPC::grpc++_reflection>")
