cmake_minimum_required(VERSION 3.25)
project(cor_toolkit VERSION 0.1.0 LANGUAGES CXX)

# Restitution toolkit: drop-test frames -> COR per bounce -> fitted dynamic law -> DEM validation.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(COR_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(COR_BUILD_TESTS "Build the GoogleTest suite" ON)
option(COR_BUILD_BENCH "Build the benchmark programs" ON)

add_compile_options(-Wall -Wextra)
if(COR_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 CONFIG QUIET)
find_package(Threads REQUIRED)

include(cmake/CorHelpers.cmake)

# The LAMMPS plugin (lammps/CMakeLists.txt) takes our libraries in whole: position-independent code then.
if(COR_LAMMPS_PLUGIN_SOURCE)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

add_subdirectory(common)
# Modules; each is optional until it exists (they arrive issue by issue). lammps/ is also optional on the
# machine: on when LAMMPS and its headers are found (scripts/setup_lammps.sh).
set(COR_SKIP_MODULES "" CACHE STRING "Modules not to build (e.g. cfd)")
foreach(module tracker fitting dem cfd lammps)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt AND NOT module IN_LIST COR_SKIP_MODULES)
    add_subdirectory(${module})
  endif()
endforeach()
add_subdirectory(apps/cor)
if(TARGET cor_lammps_styles)
  add_subdirectory(apps/cor-lammps)
endif()

if(COR_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

if(COR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
