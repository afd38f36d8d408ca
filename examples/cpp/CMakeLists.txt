# The C++ host host.cpp of an installed clustray, found through its CMake package:
#
#   make install PREFIX=/usr/local                   # in the clustray repository
#   cmake -S examples/cpp -B build-host              # -DCMAKE_PREFIX_PATH=PREFIX if not a system prefix
#   cmake --build build-host && build-host/clustray-cmake-host [SCENE.obj]
#
# This directory uses nothing else of the repository: copy it anywhere.
cmake_minimum_required(VERSION 3.16)
project(clustray_cmake_host LANGUAGES CXX)

find_package(clustray 0.1 REQUIRED)
find_package(Threads REQUIRED)

add_executable(clustray-cmake-host host.cpp)
target_compile_features(clustray-cmake-host PRIVATE cxx_std_17)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(clustray-cmake-host PRIVATE -Wall -Wextra -pedantic)
endif()
target_link_libraries(clustray-cmake-host PRIVATE clustray::clustray Threads::Threads)

enable_testing()
# Without a scene: the closed-form checks on a square made from arrays.
add_test(NAME clustray-cmake-host COMMAND clustray-cmake-host)
