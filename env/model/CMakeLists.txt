cleanarena_add_library(cleanarena_model
  SOURCES transition_counts.cc reward.cc
  DEPS cleanarena_core)
