# Every benchmark pairs what we measure ("<name>/ours") with its floor ("<name>/floor") in the
# same binary run; scripts/bench_summary.py turns the pairs into build/bench/summary.json.
cleanarena_add_benchmark(bench_grid_env SOURCES grid_env_bench.cc DEPS cleanarena_grid_env)
