cmake_minimum_required(VERSION 3.25)
project(hardline VERSION 0.1.0 LANGUAGES C CXX)

# One build for the engine, the CLI, the benchmarks and the tests (docs/design.md "Layout").
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# Fuzzing (tests/fuzz, scripts/fuzz.sh): libFuzzer targets under ASan and UBSan. Clang only;
# every target of such a build is instrumented (coverage, ASan, UBSan), so it gets its own
# build folder (build-fuzz) and builds only the fuzz targets (`--target hardline-fuzz`).
option(HARDLINE_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang, e.g. clang++-14)" OFF)
if(HARDLINE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "HARDLINE_FUZZ needs clang: -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14")
  endif()
  # UBSan findings abort (not just print), so libFuzzer counts them as crashes.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g
                      -fsanitize-ignorelist=${CMAKE_SOURCE_DIR}/tests/fuzz/sanitizer_ignorelist.txt)
  add_link_options(-fsanitize=address,undefined)
endif()

# --- Dependencies: Debian 12 packages only (scripts/install-deps.sh) -------------
find_package(Threads REQUIRED)
find_package(TBB 2021 CONFIG REQUIRED)
find_package(embree 3.13 CONFIG REQUIRED)
find_package(OpenMesh CONFIG REQUIRED)
find_package(TinyGLTF CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(CLI11 2 CONFIG REQUIRED)
# OpenVDB 10 ships only a Find module (TOOLCHAIN.md); its folder is searched for this one
# package so its FindTBB does not shadow TBB's config elsewhere. Only kernels/scene/volume.cpp
# includes OpenVDB.
set(_hl_module_path ${CMAKE_MODULE_PATH})
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
set(CMAKE_MODULE_PATH ${_hl_module_path})
find_package(libjpeg-turbo CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenImageIO 2.4 CONFIG REQUIRED)
# The Debian target names /usr/include/opencv4, which is not installed (TOOLCHAIN.md).
get_target_property(_oiio_inc OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
list(FILTER _oiio_inc EXCLUDE REGEX "opencv4")
set_target_properties(OpenImageIO::OpenImageIO PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_oiio_inc}")
find_package(PkgConfig REQUIRED)
pkg_check_modules(OCIO REQUIRED IMPORTED_TARGET OpenColorIO>=2.1)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
find_package(GTest CONFIG REQUIRED)
find_package(benchmark CONFIG QUIET)

enable_testing()

add_subdirectory(cli)
add_subdirectory(kernels)
add_subdirectory(protocol)
add_subdirectory(client)
add_subdirectory(server)
add_subdirectory(bench)
add_subdirectory(tests)
