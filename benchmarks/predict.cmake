# One whole prediction (encoder once, N sampling steps) at the released size, per sampler.
t2a_add_benchmark(bench_predict ${CMAKE_CURRENT_LIST_DIR}/bench_predict.cpp)
