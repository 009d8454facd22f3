# Agents depend only on env/core and env/model: never on Bullet, GL or gRPC (DESIGN §2).
cleanarena_add_library(cleanarena_agents
  SOURCES agent.cc episode.cc random_agent.cc
  DEPS cleanarena_core cleanarena_model)
