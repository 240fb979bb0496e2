# Network benchmarks: GEMM, attention core, DiT block and forward at the released size, encoder.
# benchmarks/compare_pytorch.py runs this binary next to the same shapes in PyTorch.
t2a_add_benchmark(bench_nn ${CMAKE_CURRENT_LIST_DIR}/bench_nn.cpp)
