cmake_minimum_required(VERSION 3.25)
project(volskin VERSION 0.1.0 LANGUAGES CXX)

option(VOLSKIN_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
option(VOLSKIN_NATIVE "Optimise for the building machine (-march=native)" OFF)
option(VOLSKIN_BUILD_TESTS "Build the Boost.Test suite" ON)
option(VOLSKIN_BUILD_BENCH "Build the Google Benchmark binary" ON)
set(VOLSKIN_SANITIZE "" CACHE STRING
    "Sanitizers for every target, e.g. address,undefined (CI's sanitizer leg; see fuzz/README.md)")
option(VOLSKIN_FUZZ "Build the libFuzzer targets in fuzz/ (clang only; implies VOLSKIN_SANITIZE=address,undefined)" OFF)
option(VOLSKIN_TINYGLTF_FROM_HEADER
  "Compile tinygltf from Debian's header into the build (instrumented by the sanitizers) instead of linking its shared library" OFF)
option(VOLSKIN_PCH "Precompiled headers for the heavy third-party headers: CLI11, nlohmann/json and fmt in the
  commands, Boost.Test, json and fmt in the tests (docs/development.md: not faster in the cold builds measured here;
  ccache needs sloppiness pch_defines,time_macros)" OFF)
set(VOLSKIN_DATA_DEFAULT "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Shared test assets (overridden at run time by the VOLSKIN_DATA environment variable)")

# ccache caches a translation unit that uses a precompiled header only with sloppiness
# pch_defines,time_macros: a ccache launcher (CMAKE_CXX_COMPILER_LAUNCHER=ccache) gets them here.
if(VOLSKIN_PCH AND CMAKE_CXX_COMPILER_LAUNCHER MATCHES "(^|/)ccache$")
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_SLOPPINESS=pch_defines,time_macros
    ${CMAKE_CXX_COMPILER_LAUNCHER})
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
include(GNUInstallDirs)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(CGAL REQUIRED)
find_package(OpenMesh REQUIRED CONFIG)

# The Python module (python/, VOLSKIN_PYTHON) links the static libraries into a shared object:
# they are then compiled position-independent (-fPIC; no semantic interposition, so that inlining
# stays as in an executable). The system Python (Debian's pybind11 and numpy; the interpreter
# Blender 3.4 runs), not the pyenv shim on PATH. Off in the sanitizer leg (.ci/run).
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3.11 QUIET COMPONENTS Interpreter Development.Module NumPy)
if(Python_FOUND)
  find_package(pybind11 CONFIG QUIET)
endif()
option(VOLSKIN_PYTHON "Build the Python module (pybind11) into build/python" ${pybind11_FOUND})
if(VOLSKIN_PYTHON)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
  add_compile_options($<$<CXX_COMPILER_ID:GNU,Clang>:-fno-semantic-interposition>)
endif()

# Sanitizers and fuzzing instrument every target of the build (see fuzz/README.md).
if(VOLSKIN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VOLSKIN_FUZZ=ON needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  if(VOLSKIN_SANITIZE STREQUAL "")
    set(VOLSKIN_SANITIZE address,undefined)
  endif()
  set(VOLSKIN_TINYGLTF_FROM_HEADER ON)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(NOT VOLSKIN_SANITIZE STREQUAL "")
  add_compile_options(-fsanitize=${VOLSKIN_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${VOLSKIN_SANITIZE} -fno-sanitize-recover=all)
endif()
# tinygltf: Debian's shared library, or its header compiled here so that sanitizers and the
# fuzzers' coverage reach into the parser.
if(VOLSKIN_TINYGLTF_FROM_HEADER)
  add_library(volskin_tinygltf STATIC cmake/tinygltf.cpp)
  target_compile_features(volskin_tinygltf PUBLIC cxx_std_20)
  target_link_libraries(volskin_tinygltf PUBLIC nlohmann_json::nlohmann_json)
else()
  add_library(volskin_tinygltf INTERFACE)
  target_link_libraries(volskin_tinygltf INTERFACE TinyGLTF::TinyGLTF)
endif()

add_library(volskin_warnings INTERFACE)
target_compile_options(volskin_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict> $<$<BOOL:${VOLSKIN_WARNINGS_AS_ERRORS}>:-Werror>)
add_library(volskin_flags INTERFACE)
target_compile_features(volskin_flags INTERFACE cxx_std_20)
if(VOLSKIN_NATIVE)
  target_compile_options(volskin_flags INTERFACE -march=native)
endif()

# volskin::core — maths and per-frame kernels; neither CGAL nor OpenMesh.
file(GLOB_RECURSE core_sources CONFIGURE_DEPENDS src/core/*.cpp)
add_library(volskin_core ${core_sources})
add_library(volskin::core ALIAS volskin_core)
target_include_directories(volskin_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(volskin_core PUBLIC volskin_flags Eigen3::Eigen TBB::tbb nlohmann_json::nlohmann_json
  PRIVATE volskin_warnings fmt::fmt)
# The corrector gives the same bits with every kernel level (scalar, AVX2, AVX-512) and every build:
# no fused multiply-add contracted from its multiplies and additions (AVX-512 or -march=native would),
# in every source of its folder (src/core/corrector/).
file(GLOB corrector_sources CONFIGURE_DEPENDS src/core/corrector/*.cpp)
set_source_files_properties(${corrector_sources} PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")

# volskin::io — glTF (tinygltf, Debian's shared library), PC2, reports.
file(GLOB io_sources CONFIGURE_DEPENDS src/io/*.cpp)
add_library(volskin_io ${io_sources})
add_library(volskin::io ALIAS volskin_io)
target_link_libraries(volskin_io PUBLIC volskin_core nlohmann_json::nlohmann_json
  PRIVATE volskin_warnings volskin_tinygltf fmt::fmt)

# volskin::frame — one frame's correction for a host (include/volskin/frame/frame_corrector.hpp): the
# correction model and the frame pipeline without CGAL, OpenMesh or the preview page.
file(GLOB frame_sources CONFIGURE_DEPENDS src/frame/*.cpp)
add_library(volskin_frame ${frame_sources})
add_library(volskin::frame ALIAS volskin_frame)
target_link_libraries(volskin_frame PUBLIC volskin_core volskin_io PRIVATE volskin_warnings fmt::fmt)

# The headers of CGAL and OpenMesh do not build with volskin's warnings: the sources of the two
# folders turn three off (as source options: they follow the warnings volskin_warnings adds).
set(third_party_header_warnings "-Wno-conversion;-Wno-shadow;-Wno-pedantic")

# volskin::openmesh — the RegionMesh store (.om files) and the OpenMesh adapter; never includes CGAL.
file(GLOB openmesh_sources CONFIGURE_DEPENDS src/openmesh/*.cpp)
add_library(volskin_openmesh ${openmesh_sources})
add_library(volskin::openmesh ALIAS volskin_openmesh)
target_link_libraries(volskin_openmesh PUBLIC volskin_core PRIVATE volskin_io volskin_warnings OpenMeshCore fmt::fmt
  nlohmann_json::nlohmann_json)
set_source_files_properties(${openmesh_sources} PROPERTIES COMPILE_OPTIONS "${third_party_header_warnings}")

# volskin::cgal — exact checks, the SDF segmentation, remeshing: the only translation units that
# include CGAL (on OpenMesh meshes: src/cgal/openmesh_graph.hpp).
file(GLOB cgal_sources CONFIGURE_DEPENDS src/cgal/*.cpp)
add_library(volskin_cgal ${cgal_sources})
add_library(volskin::cgal ALIAS volskin_cgal)
target_link_libraries(volskin_cgal PUBLIC volskin_core PRIVATE volskin_warnings CGAL::CGAL OpenMeshCore fmt::fmt)
target_compile_definitions(volskin_cgal PRIVATE CGAL_DISABLE_ROUNDING_MATH_CHECK=ON)
set_source_files_properties(${cgal_sources} PROPERTIES COMPILE_OPTIONS "${third_party_header_warnings}")
# The exact query: no fused multiply-add contracted from its multiplies and additions either
# (-march=native would, even in its AVX-512 kernels), so that its refit kernel gives the scalar refit's bits.
set_source_files_properties(src/cgal/intersections.cpp PROPERTIES COMPILE_OPTIONS "${third_party_header_warnings};-ffp-contract=off")

# volskin::synth — generated creatures (implicit surfaces, marching tetrahedra, remeshing onto them).
file(GLOB synth_sources CONFIGURE_DEPENDS src/synth/*.cpp)
add_library(volskin_synth ${synth_sources})
add_library(volskin::synth ALIAS volskin_synth)
target_link_libraries(volskin_synth PUBLIC volskin_core PRIVATE volskin_cgal volskin_warnings fmt::fmt)

# volskin::pipeline — bake, batch and the commands' work, on top of everything else.
file(GLOB pipeline_sources CONFIGURE_DEPENDS src/pipeline/*.cpp)
add_library(volskin_pipeline ${pipeline_sources})
add_library(volskin::pipeline ALIAS volskin_pipeline)
target_link_libraries(volskin_pipeline PUBLIC volskin_core volskin_io volskin_frame volskin_openmesh volskin_cgal volskin_synth
  PRIVATE volskin_warnings fmt::fmt nlohmann_json::nlohmann_json)
# The preview page (preview/index.html, preview/app.js) is embedded into the library; the
# checkout's folder is where find_three() looks for .deps/three.
set(preview_page_cpp ${CMAKE_CURRENT_BINARY_DIR}/generated/preview_page.cpp)
add_custom_command(OUTPUT ${preview_page_cpp}
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/preview -DOUTPUT=${preview_page_cpp}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/preview/embed.cmake
  DEPENDS preview/embed.cmake preview/index.html preview/app.js VERBATIM)
target_sources(volskin_pipeline PRIVATE ${preview_page_cpp})
target_include_directories(volskin_pipeline PRIVATE src/pipeline)
set_source_files_properties(src/pipeline/preview.cpp PROPERTIES
  COMPILE_DEFINITIONS VOLSKIN_CHECKOUT_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
target_compile_definitions(volskin_pipeline PRIVATE VOLSKIN_VERSION="${PROJECT_VERSION}")

# The commands (apps/volskin/cmd_*.cpp) are a library shared by the CLI and the Python module.
file(GLOB app_sources CONFIGURE_DEPENDS apps/volskin/*.cpp)
list(REMOVE_ITEM app_sources ${CMAKE_CURRENT_SOURCE_DIR}/apps/volskin/main.cpp)
add_library(volskin_commands STATIC ${app_sources})
target_include_directories(volskin_commands PUBLIC apps/volskin)
target_link_libraries(volskin_commands PUBLIC volskin_pipeline CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json
  PRIVATE volskin_warnings)
add_executable(volskin apps/volskin/main.cpp)
target_link_libraries(volskin PRIVATE volskin_commands volskin_warnings CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json)
# CLI11 alone takes about 4.5 s per translation unit here: compiled once for the commands.
if(VOLSKIN_PCH)
  target_precompile_headers(volskin_commands PRIVATE <CLI/CLI.hpp> <nlohmann/json.hpp> <fmt/core.h>)
endif()

# The Python module volskin (python/): build/python/volskin.
if(VOLSKIN_PYTHON)
  find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(volskin_python python/volskin_module.cpp)
  set_target_properties(volskin_python PROPERTIES OUTPUT_NAME _volskin
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/python/volskin)
  target_link_libraries(volskin_python PRIVATE volskin_commands volskin_warnings fmt::fmt)
  add_custom_command(TARGET volskin_python POST_BUILD COMMAND ${CMAKE_COMMAND} -E copy_if_different
    ${CMAKE_CURRENT_SOURCE_DIR}/python/volskin/__init__.py ${CMAKE_CURRENT_BINARY_DIR}/python/volskin/__init__.py)
endif()

# The installed package: volskin::core, volskin::io and volskin::frame (no CGAL, no OpenMesh),
# the headers and find_package(volskin) (cmake/volskinConfig.cmake.in).
set_target_properties(volskin_core PROPERTIES EXPORT_NAME core)
set_target_properties(volskin_io PROPERTIES EXPORT_NAME io)
set_target_properties(volskin_frame PROPERTIES EXPORT_NAME frame)
install(TARGETS volskin_core volskin_io volskin_frame volskin_flags volskin_warnings volskin_tinygltf
  EXPORT volskinTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/volskin DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
include(CMakePackageConfigHelpers)
set(volskin_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/volskin)
configure_package_config_file(cmake/volskinConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/volskinConfig.cmake
  INSTALL_DESTINATION ${volskin_cmake_dir})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/volskinConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(EXPORT volskinTargets NAMESPACE volskin:: DESTINATION ${volskin_cmake_dir})
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/volskinConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/volskinConfigVersion.cmake
  DESTINATION ${volskin_cmake_dir})

if(VOLSKIN_BUILD_TESTS)
  enable_testing()
  find_package(Boost 1.74 REQUIRED COMPONENTS unit_test_framework)
  file(GLOB test_sources CONFIGURE_DEPENDS tests/*_test.cpp)
  # Instrumented code runs 5–10× slower: a sanitizer build gives each test twice the time.
  if(VOLSKIN_SANITIZE STREQUAL "")
    set(test_timeout 900)
  else()
    set(test_timeout 1800)
  endif()
  # ctest -j starts the tests in decreasing COST (until it has timings of its own, in
  # Testing/Temporary/CTestCostData.txt): the longest first, so that no long one starts last.
  # Rough seconds in the sanitizer leg (only their order matters); the tests not named are short.
  set(test_costs bake_regions_test.sdf_horse=70 bake_regions_test.sdf=130 bake_regions_test.capped=150
    bake_regions_test=60 segment_test.sdf=200 segment_test=50 synth_test.large=100 synth_test=60
    batch_test.signals=100 batch_test=60 slurm_test=80 preview_test.browser=100 preview_test=40
    segment_pieces_test.sdf=80 segment_pieces_test=30 bake_test=80 contact_test=60 bake_gltf_test=40
    character_test=40 gltf_write_test=40 hostile_test=30 bake_memory_test.long=40)
  foreach(cost ${test_costs})
    string(REPLACE "=" ";" cost ${cost})
    list(GET cost 0 entry)
    list(GET cost 1 seconds)
    set(test_cost_${entry} ${seconds})
  endforeach()
  file(GLOB test_support CONFIGURE_DEPENDS tests/support/*.cpp)
  add_library(volskin_test_support STATIC ${test_support})
  target_include_directories(volskin_test_support PUBLIC tests)
  target_link_libraries(volskin_test_support PUBLIC volskin_pipeline Boost::unit_test_framework
    PRIVATE volskin_warnings volskin_tinygltf fmt::fmt)
  target_compile_definitions(volskin_test_support PUBLIC BOOST_TEST_DYN_LINK
    VOLSKIN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}" VOLSKIN_DATA_DEFAULT="${VOLSKIN_DATA_DEFAULT}"
    VOLSKIN_APP="$<TARGET_FILE:volskin>")
  # Boost.Test, json and fmt compiled once for the support library and once for the tests (the
  # first test's, which the others reuse: executables and libraries differ in -fPIE / -fPIC). A
  # test's `#define BOOST_TEST_MODULE` then comes after Boost.Test's headers and makes no main():
  # tests/support/test_main.cpp gives it one (the linker takes it only where the test has none).
  set(test_pch_headers <boost/test/unit_test.hpp> <nlohmann/json.hpp> <fmt/core.h>)
  set(test_pch_host "")
  if(VOLSKIN_PCH)
    target_precompile_headers(volskin_test_support PRIVATE ${test_pch_headers})
  endif()
  foreach(test_source ${test_sources})
    get_filename_component(test_name ${test_source} NAME_WE)
    add_executable(${test_name} ${test_source})
    target_link_libraries(${test_name} PRIVATE volskin_test_support volskin_warnings fmt::fmt
      nlohmann_json::nlohmann_json)
    add_dependencies(${test_name} volskin)
    if(VOLSKIN_PCH AND test_pch_host STREQUAL "")
      set(test_pch_host ${test_name})
      target_precompile_headers(${test_name} PRIVATE ${test_pch_headers})
    elseif(VOLSKIN_PCH)
      target_precompile_headers(${test_name} REUSE_FROM ${test_pch_host})
    endif()
    # A long test executable is split into CTest entries by Boost.Test labels, so that ctest -j
    # keeps every core busy to the end: the cases labelled L (`*boost::unit_test::label("L")`)
    # run as the entry <test>.L, every case without a label as <test>. An entry that matches no
    # case fails (Boost.Test: "no test cases matching filter").
    file(READ ${test_source} source_text)
    string(REGEX MATCHALL "unit_test::label\\(\"[A-Za-z0-9_]+\"\\)" labels "${source_text}")
    list(TRANSFORM labels REPLACE "unit_test::label\\(\"([A-Za-z0-9_]+)\"\\)" "\\1")
    list(REMOVE_DUPLICATES labels)
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${test_source})
    set(unlabelled "")
    foreach(label ${labels})
      add_test(NAME ${test_name}.${label} COMMAND ${test_name} --run_test=@${label} --log_level=test_suite
        --report_level=short)
      list(APPEND unlabelled "!@${label}")
    endforeach()
    set(entries ${test_name})
    if(unlabelled)
      list(JOIN unlabelled ":" filter)
      add_test(NAME ${test_name} COMMAND ${test_name} --run_test=${filter} --log_level=test_suite --report_level=short)
      list(TRANSFORM labels PREPEND "${test_name}." OUTPUT_VARIABLE label_entries)
      list(APPEND entries ${label_entries})
    else()
      add_test(NAME ${test_name} COMMAND ${test_name} --log_level=test_suite --report_level=short)
    endif()
    set_tests_properties(${entries} PROPERTIES TIMEOUT ${test_timeout})
    # CTest label `unit` (`ctest -L unit`, about a minute): the quick procedural tests, made by the
    # test itself — the entry of cases without a Boost.Test label (labels mark the long cases) of
    # every test file that needs no shared asset and no external tool.
    if(NOT source_text MATCHES "shared_asset\\(|tool_available\\(")
      set_tests_properties(${test_name} PROPERTIES LABELS unit)
    endif()
    foreach(entry ${entries})
      if(DEFINED test_cost_${entry})
        set_tests_properties(${entry} PROPERTIES COST ${test_cost_${entry}})
      endif()
    endforeach()
  endforeach()
  # The SDF segmentations of the Horse, the Wolf and the T-Rex, each made once per ctest run for
  # the entries that read them (test::sdf_segmentation; a test run outside ctest makes its own).
  set(sdf_fixtures ${CMAKE_CURRENT_BINARY_DIR}/test-fixtures/sdf)
  foreach(asset Horse Wolf Trex)
    string(TOLOWER ${asset} fixture)
    add_test(NAME sdf_${fixture}_fixture COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:volskin>
      -DDATA_DEFAULT=${VOLSKIN_DATA_DEFAULT} -DASSET=quaternius/${asset}.glb -DOUTPUT=${sdf_fixtures}/${asset}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/tests/sdf_fixture.cmake)
    set_tests_properties(sdf_${fixture}_fixture PROPERTIES FIXTURES_SETUP sdf_${fixture} TIMEOUT ${test_timeout} COST 150)
  endforeach()
  set_tests_properties(bake_regions_test.sdf_horse segment_pieces_test.sdf PROPERTIES FIXTURES_REQUIRED sdf_horse
    ENVIRONMENT VOLSKIN_SDF_FIXTURES=${sdf_fixtures})
  set_tests_properties(bake_regions_test.sdf PROPERTIES FIXTURES_REQUIRED "sdf_wolf;sdf_trex"
    ENVIRONMENT VOLSKIN_SDF_FIXTURES=${sdf_fixtures})
  set_tests_properties(segment_test.sdf PROPERTIES FIXTURES_REQUIRED "sdf_horse;sdf_wolf"
    ENVIRONMENT VOLSKIN_SDF_FIXTURES=${sdf_fixtures})
  # The exact self-intersection query is checked against CGAL's own PMP::self_intersections.
  target_link_libraries(self_intersections_test PRIVATE CGAL::CGAL)
  target_compile_definitions(self_intersections_test PRIVATE CGAL_DISABLE_ROUNDING_MATH_CHECK=ON)
  set_source_files_properties(tests/self_intersections_test.cpp PROPERTIES COMPILE_OPTIONS
    "-Wno-conversion;-Wno-shadow;-Wno-pedantic")
  # find_package(volskin) from a project outside the tree (tests/package): one corrected frame, no CGAL.
  set(package_test_args "")
  if(NOT VOLSKIN_SANITIZE STREQUAL "")
    set(package_test_args "-DCMAKE_CXX_FLAGS=-fsanitize=${VOLSKIN_SANITIZE}")
  endif()
  add_test(NAME package_test COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_CURRENT_BINARY_DIR}
    -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR} -DASSET=${CMAKE_CURRENT_SOURCE_DIR}/data/limb.glb
    -DCXX=${CMAKE_CXX_COMPILER} "-DEXTRA_ARGS=${package_test_args}" -P ${CMAKE_CURRENT_SOURCE_DIR}/tests/package/run.cmake)
  set_tests_properties(package_test PROPERTIES TIMEOUT 300)

  if(VOLSKIN_PYTHON)
    add_test(NAME python_test COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider
      ${CMAKE_CURRENT_SOURCE_DIR}/python/tests)
    set_tests_properties(python_test PROPERTIES TIMEOUT 600 ENVIRONMENT
      "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR}/python;VOLSKIN_APP=$<TARGET_FILE:volskin>;VOLSKIN_DATA_DEFAULT=${VOLSKIN_DATA_DEFAULT}")
    # The Blender add-on (blender/volskin_addon) on the Fox through FBX, headless (Debian's blender).
    find_program(BLENDER_EXECUTABLE blender)
    if(BLENDER_EXECUTABLE)
      add_test(NAME blender_test COMMAND ${BLENDER_EXECUTABLE} -b --factory-startup --python-exit-code 1
        --python ${CMAKE_CURRENT_SOURCE_DIR}/blender/tests/test_addon.py -- ${VOLSKIN_DATA_DEFAULT}
        ${CMAKE_CURRENT_BINARY_DIR}/blender_test)
      set_tests_properties(blender_test PROPERTIES TIMEOUT 600 ENVIRONMENT
        "VOLSKIN_PYTHON_PATH=${CMAKE_CURRENT_BINARY_DIR}/python;BLENDER_USER_SCRIPTS=${CMAKE_CURRENT_BINARY_DIR}/blender_scripts")
    endif()
  endif()

  # Regenerates data/limb.glb, the embedded sample creature (see data/README.md).
  add_executable(volskin_make_sample data/make_sample.cpp)
  target_link_libraries(volskin_make_sample PRIVATE volskin_test_support volskin_warnings)
  include(tests/docs.cmake)
endif()

if(VOLSKIN_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB bench_sources CONFIGURE_DEPENDS bench/*.cpp)
  add_executable(volskin_bench ${bench_sources})
  target_link_libraries(volskin_bench PRIVATE volskin_pipeline volskin_warnings benchmark::benchmark fmt::fmt)
  target_include_directories(volskin_bench PRIVATE src)
  target_compile_definitions(volskin_bench PRIVATE VOLSKIN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    VOLSKIN_DATA_DEFAULT="${VOLSKIN_DATA_DEFAULT}")
endif()

if(VOLSKIN_FUZZ)
  add_subdirectory(fuzz)
endif()

# The API reference of the public headers (Doxygen), only when Doxygen is installed:
# `cmake --build build --target docs` writes build/docs/html/index.html; any warning (an undocumented
# public function or type) fails the target. Never part of the default build, never committed.
find_package(Doxygen QUIET)
if(DOXYGEN_FOUND)
  set(VOLSKIN_DOCS_OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/docs)
  configure_file(cmake/Doxyfile.in ${VOLSKIN_DOCS_OUTPUT}/Doxyfile @ONLY)
  # Always runs (a few seconds): a failed run must not leave a page that looks up to date.
  add_custom_target(docs
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${VOLSKIN_DOCS_OUTPUT}/html
    COMMAND ${DOXYGEN_EXECUTABLE} ${VOLSKIN_DOCS_OUTPUT}/Doxyfile
    COMMENT "API reference (Doxygen): ${VOLSKIN_DOCS_OUTPUT}/html/index.html" VERBATIM)
endif()
