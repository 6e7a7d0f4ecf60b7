# The forceinv firmware core, its host unit tests and the software-in-the-loop twin.
#   cmake -S firmware -B build/firmware -DCMAKE_BUILD_TYPE=Release
#   cmake --build build/firmware -j2 && ctest --test-dir build/firmware --output-on-failure
cmake_minimum_required(VERSION 3.16)
project(forceinv_firmware LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()
# The executables land in the build folder itself: build/firmware/forceinv_twin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

add_compile_options(-Wall -Wextra -Werror)

add_library(forceinv_core STATIC
  core/src/fw_command.cpp
  core/src/fw_control.cpp
  core/src/fw_crc.cpp
  core/src/fw_datagram.cpp
  core/src/fw_joystick.cpp
  core/src/fw_nodes.cpp
  core/src/fw_sha256.cpp
  core/src/fw_telemetry.cpp)
target_include_directories(forceinv_core PUBLIC core/src)

add_executable(forceinv_fw_tests tests/main.cpp tests/check.cpp tests/test_core.cpp)
target_link_libraries(forceinv_fw_tests PRIVATE forceinv_core)

add_executable(forceinv_twin twin/twin.cpp)
target_link_libraries(forceinv_twin PRIVATE forceinv_core)

enable_testing()
add_test(NAME firmware_core COMMAND forceinv_fw_tests)
