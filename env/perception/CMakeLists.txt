find_package(OpenCV REQUIRED COMPONENTS core imgproc ml)
cleanarena_add_library(cleanarena_perception
  SOURCES table_detector.cc color_classifier.cc cell_state_estimator.cc reset_perception.cc
  DEPS cleanarena_core cleanarena_robot Eigen3::Eigen
  PRIVATE_DEPS ${OpenCV_LIBS})
target_include_directories(cleanarena_perception SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
