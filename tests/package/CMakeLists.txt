# A program outside the volskin tree: find_package(volskin) and one corrected frame (tests/package/run.cmake
# installs volskin into the build tree, builds this and checks that no CGAL or OpenMesh library is linked).
cmake_minimum_required(VERSION 3.25)
project(volskin_package_test LANGUAGES CXX)
find_package(volskin 0.1 REQUIRED)
add_executable(correct_frame correct_frame.cpp)
target_link_libraries(correct_frame PRIVATE volskin::frame)
