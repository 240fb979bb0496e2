# Algorithm 1 end to end (filter, back-projection, rigid groups, per-step PnP, smoothing, resampling).
t2a_add_benchmark(bench_motion ${CMAKE_CURRENT_LIST_DIR}/bench_motion.cpp)
target_include_directories(bench_motion PRIVATE ${PROJECT_SOURCE_DIR}/tests)
