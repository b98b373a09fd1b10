# The ros2_control-shaped controller over libafc, built against the installed library:
#
#   tools/install-capi.sh --prefix "$PREFIX" --features emulator
#   cmake -S examples/cpp -B build/cpp -DCMAKE_PREFIX_PATH="$PREFIX"
#   cmake --build build/cpp && build/cpp/afc_ros2_control_example
#
# -DAFC_STATIC=ON links libafc.a instead of libafc.so.
cmake_minimum_required(VERSION 3.16)
project(afc_ros2_control_example LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
option(AFC_STATIC "link libafc.a instead of libafc.so" OFF)

# The controller alone is the default build of libafc; this harness also drives the emulator.
find_package(afc 0.4 REQUIRED COMPONENTS emulator)

add_executable(afc_ros2_control_example main.cpp afc_controller.cpp)
target_compile_options(afc_ros2_control_example PRIVATE -Wall -Wextra -Wpedantic -Werror)
if(AFC_STATIC)
  target_link_libraries(afc_ros2_control_example PRIVATE afc::afc_static)
else()
  target_link_libraries(afc_ros2_control_example PRIVATE afc::afc)
endif()
