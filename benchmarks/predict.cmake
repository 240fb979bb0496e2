# One whole prediction (encoder once, N sampling steps) at the released size, per sampler, and of the shipped small
# track model.
t2a_add_benchmark(bench_predict ${CMAKE_CURRENT_LIST_DIR}/bench_predict.cpp)
target_compile_definitions(bench_predict PRIVATE T2A_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
