# Agents depend only on env/core and env/model: never on Bullet, GL or gRPC (docs/architecture.md).
cleanarena_add_library(cleanarena_agents
  SOURCES agent.cc episode.cc random_agent.cc dirt_belief.cc transition_learner.cc lookahead_planner.cc
          coverage_agents.cc tournament.cc stats.cc
  DEPS cleanarena_core cleanarena_model)
