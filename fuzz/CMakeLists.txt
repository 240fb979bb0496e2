# libFuzzer targets over the parsers of untrusted files. Needs clang (CXX=clang++).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "TRACK2ACT_BUILD_FUZZERS needs clang: configure with CXX=clang++")
endif()

function(t2a_add_fuzzer name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE track2act::track2act)
  target_compile_options(${name} PRIVATE -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endfunction()

t2a_add_fuzzer(t2a_fuzz_safetensors fuzz_safetensors.cpp)
t2a_add_fuzzer(t2a_fuzz_tracks_json fuzz_tracks_json.cpp)
