# libFuzzer targets over the parsers of untrusted files. Needs clang (CXX=clang++).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "TRACK2ACT_BUILD_FUZZERS needs clang: configure with CXX=clang++")
endif()

function(t2a_add_fuzzer name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE track2act::track2act)
  target_compile_options(${name} PRIVATE -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endfunction()

t2a_add_fuzzer(t2a_fuzz_safetensors fuzz_safetensors.cpp)
t2a_add_fuzzer(t2a_fuzz_tracks_json fuzz_tracks_json.cpp)
# stb compiled once, instrumented, for both image fuzzers.
add_library(t2a_fuzz_stb OBJECT stb_image_instrumented.cpp)
target_link_libraries(t2a_fuzz_stb PRIVATE track2act::stb)
target_compile_options(t2a_fuzz_stb PRIVATE -g -O1 -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all)
t2a_add_fuzzer(t2a_fuzz_image fuzz_image.cpp $<TARGET_OBJECTS:t2a_fuzz_stb>)
t2a_add_fuzzer(t2a_fuzz_image16 fuzz_image16.cpp $<TARGET_OBJECTS:t2a_fuzz_stb>)
t2a_add_fuzzer(t2a_fuzz_points fuzz_points.cpp)
t2a_add_fuzzer(t2a_fuzz_task fuzz_task.cpp)
target_include_directories(t2a_fuzz_task PRIVATE ${PROJECT_SOURCE_DIR}/examples/sim)  # task_spec.hpp: no MuJoCo
