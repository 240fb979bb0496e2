# Network layers, ResNet18-GN and DiT against the PyTorch reference files in tests/data/nn
# (written by tools/make_reference.py).
t2a_add_test(t2a_tests_nn test_layers.cpp test_dit.cpp test_resnet.cpp test_alloc.cpp test_bf16.cpp)
# A build without the bf16 kernel: the errors for asking for it, and automatic falling back to fp32.
t2a_add_test(t2a_tests_nn_no_bf16 test_bf16_unsupported.cpp)
target_compile_definitions(t2a_tests_nn_no_bf16 PRIVATE T2A_NN_NO_BF16)

# The same parity tests through the AVX2 and the portable scalar micro-kernels, so the fallbacks stay correct
# (CI's sanitizer build skips these copies: same code, other kernels, already checked in the plain build).
option(TRACK2ACT_TEST_KERNEL_VARIANTS "Also run the nn parity tests through the AVX2 and portable kernels" ON)
if(TRACK2ACT_TEST_KERNEL_VARIANTS)
  t2a_add_test(t2a_tests_nn_avx2 test_layers.cpp test_dit.cpp)
  target_compile_definitions(t2a_tests_nn_avx2 PRIVATE T2A_NN_NO_AVX512)
  t2a_add_test(t2a_tests_nn_portable test_layers.cpp test_dit.cpp)
  target_compile_definitions(t2a_tests_nn_portable PRIVATE T2A_NN_PORTABLE_KERNEL)
endif()

# The checkpoint converter, where Debian's python3-torch is there (CI has no torch: the test is skipped).
add_executable(t2a_nn_load_checkpoint load_checkpoint.cpp)
target_link_libraries(t2a_nn_load_checkpoint PRIVATE track2act::track2act track2act_dev_flags)
add_test(NAME nn_convert_checkpoint
         COMMAND /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/test_convert_checkpoint.sh ${PROJECT_SOURCE_DIR}
                 $<TARGET_FILE:t2a_nn_load_checkpoint>)
set_tests_properties(nn_convert_checkpoint PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
