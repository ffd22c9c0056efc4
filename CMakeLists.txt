# Slerp Keys: the quatbezier C++ core, its Python module and the C++ tests.
#
#   cmake -S . -B build && cmake --build build -j && ctest --test-dir build
#
# Options: QUATBEZIER_BUILD_PYTHON (module `quatbezier`), QUATBEZIER_BUILD_TESTS
# (GoogleTest), QUATBEZIER_SANITIZE (AddressSanitizer + UBSan on the core and
# the tests). Release is the default build type: the module is always built
# optimised unless a build type is asked for. The module needs pybind11 >= 2.13:
#   cmake -S . -B build -Dpybind11_DIR="$(python3 build_addon.py --pybind11-cmakedir)"
cmake_minimum_required(VERSION 3.16)

file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/VERSION" SLERP_KEYS_VERSION LIMIT_COUNT 1)
project(slerp_keys VERSION ${SLERP_KEYS_VERSION} LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(QUATBEZIER_BUILD_PYTHON "Build the quatbezier Python module" ON)
option(QUATBEZIER_BUILD_TESTS "Build the C++ unit tests (GoogleTest)" ON)
option(QUATBEZIER_SANITIZE "Build core and tests with ASan and UBSan" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

find_package(Threads REQUIRED)

# GLM is header-only: use its CMake package where there is one, else the header.
find_package(glm CONFIG QUIET)
if(NOT TARGET glm::glm)
  find_path(GLM_INCLUDE_DIR glm/glm.hpp)
  if(NOT GLM_INCLUDE_DIR)
    message(FATAL_ERROR "GLM not found: install the Debian package libglm-dev")
  endif()
  add_library(glm::glm INTERFACE IMPORTED)
  set_target_properties(glm::glm PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${GLM_INCLUDE_DIR}")
endif()

set(QB_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
# No errno for sqrt & co lets the compiler inline them; the core never reads errno.
set(QB_FLAGS -fno-math-errno)
set(QB_SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)

add_library(quatbezier_core STATIC
  native/src/channels.cpp
  native/src/curve.cpp
  native/src/errors.cpp
  native/src/parallel.cpp
  native/src/reduce.cpp)
target_include_directories(quatbezier_core PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/native/include")
target_link_libraries(quatbezier_core PUBLIC glm::glm Threads::Threads)
target_compile_options(quatbezier_core PRIVATE ${QB_WARNINGS} ${QB_FLAGS})
# GLM's quaternions are plain structs here: no SIMD layouts, default precision.
target_compile_definitions(quatbezier_core PUBLIC GLM_FORCE_CXX17 GLM_ENABLE_EXPERIMENTAL)
if(QUATBEZIER_SANITIZE)
  target_compile_options(quatbezier_core PUBLIC ${QB_SANITIZE_FLAGS})
  target_link_options(quatbezier_core PUBLIC ${QB_SANITIZE_FLAGS})
endif()

if(QUATBEZIER_BUILD_PYTHON)
  find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
  # PyPI's pybind11, the version build_addon.py pins (2.13 is the first for
  # Python 3.13 and NumPy 2; Debian 12's 2.10 is too old):
  #   -Dpybind11_DIR="$(python3 build_addon.py --pybind11-cmakedir)"
  find_package(pybind11 2.13 CONFIG)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "pybind11 2.13 or newer not found (Debian 12's 2.10 is too old): configure with "
                        "-Dpybind11_DIR=\"$(python3 build_addon.py --pybind11-cmakedir)\"")
  endif()
  pybind11_add_module(quatbezier native/python/quatbezier_module.cpp)
  target_link_libraries(quatbezier PRIVATE quatbezier_core)
  target_compile_options(quatbezier PRIVATE ${QB_WARNINGS} ${QB_FLAGS})
  target_compile_definitions(quatbezier PRIVATE QUATBEZIER_VERSION="${PROJECT_VERSION}")
endif()

if(QUATBEZIER_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_executable(quatbezier_tests
    native/tests/test_slerp.cpp
    native/tests/test_construction.cpp
    native/tests/test_curve.cpp
    native/tests/test_errors.cpp
    native/tests/test_reduce.cpp
    native/tests/test_shape.cpp)
  target_link_libraries(quatbezier_tests PRIVATE quatbezier_core GTest::gtest GTest::gtest_main)
  target_compile_options(quatbezier_tests PRIVATE ${QB_WARNINGS})
  include(GoogleTest)
  gtest_discover_tests(quatbezier_tests DISCOVERY_TIMEOUT 60)
endif()
