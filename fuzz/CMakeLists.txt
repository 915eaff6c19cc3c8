# libFuzzer targets (VOLSKIN_FUZZ=ON, clang): see README.md in this folder. Each links only what
# the reader it fuzzes needs: the .om reader is compiled on its own, without the CGAL sources.
add_library(volskin_fuzz_scratch STATIC scratch.cpp)
target_link_libraries(volskin_fuzz_scratch PUBLIC volskin_flags PRIVATE volskin_warnings)

add_library(volskin_fuzz_region_mesh STATIC ${PROJECT_SOURCE_DIR}/src/openmesh/region_mesh.cpp
  ${PROJECT_SOURCE_DIR}/src/openmesh/om_check.cpp)
target_link_libraries(volskin_fuzz_region_mesh PUBLIC volskin_core PRIVATE volskin_io OpenMeshCore fmt::fmt)

foreach(pair "gltf:volskin_io" "region_mesh:volskin_fuzz_region_mesh" "region_settings:volskin_core")
  string(REPLACE ":" ";" pair "${pair}")
  list(GET pair 0 target)
  list(GET pair 1 library)
  add_executable(${target}_fuzzer ${target}_fuzzer.cpp)
  target_link_libraries(${target}_fuzzer PRIVATE volskin_fuzz_scratch ${library} volskin_warnings
    nlohmann_json::nlohmann_json)
  target_link_options(${target}_fuzzer PRIVATE -fsanitize=fuzzer)
endforeach()
