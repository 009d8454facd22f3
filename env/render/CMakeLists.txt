set(OpenGL_GL_PREFERENCE GLVND)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
cleanarena_add_library(cleanarena_render
  SOURCES egl_context.cc camera.cc scene_renderer.cc
  DEPS cleanarena_core cleanarena_robot Eigen3::Eigen
  PRIVATE_DEPS OpenGL::OpenGL OpenGL::EGL)
