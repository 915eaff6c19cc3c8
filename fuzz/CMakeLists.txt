# libFuzzer targets (VOLSKIN_FUZZ=ON, clang): see README.md in this folder.
add_library(volskin_fuzz_scratch STATIC scratch.cpp)
target_link_libraries(volskin_fuzz_scratch PUBLIC volskin_flags PRIVATE volskin_warnings)

foreach(target gltf region_mesh region_settings)
  add_executable(${target}_fuzzer ${target}_fuzzer.cpp)
  target_link_libraries(${target}_fuzzer PRIVATE volskin_fuzz_scratch volskin_pipeline volskin_warnings
    nlohmann_json::nlohmann_json)
  target_link_options(${target}_fuzzer PRIVATE -fsanitize=fuzzer)
endforeach()
