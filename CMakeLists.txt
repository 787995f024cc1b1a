cmake_minimum_required(VERSION 3.20)
project(dpems VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Header-only C++20 dynamic programming over N-dimensional state grids")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(DPEMS_TOP_LEVEL OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(DPEMS_TOP_LEVEL ON)
endif()

# An unoptimised build is 10-50x slower: as the top-level project, build Release unless told
# otherwise (single-configuration generators; multi-config ones choose at build time).
get_property(DPEMS_MULTI_CONFIG GLOBAL PROPERTY GENERATOR_IS_MULTI_CONFIG)
if(DPEMS_TOP_LEVEL AND NOT DPEMS_MULTI_CONFIG AND NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING
      "Build type (Debug, Release, RelWithDebInfo, MinSizeRel); Release by default" FORCE)
  message(STATUS "dpems: no CMAKE_BUILD_TYPE given, building Release")
endif()

option(DPEMS_BUILD_TESTS "Build the dpems tests" ${DPEMS_TOP_LEVEL})
option(DPEMS_BUILD_EXAMPLES "Build the dpems examples" ${DPEMS_TOP_LEVEL})
option(DPEMS_BUILD_BENCHMARKS "Build the dpems benchmarks (needs Google Benchmark)" OFF)
option(DPEMS_NATIVE
  "Compile the project's own targets with -march=native -mprefer-vector-width=512" OFF)
option(DPEMS_SANITIZE "Build the project's own targets with ASan+UBSan" OFF)
option(DPEMS_TSAN "Build the project's own targets with ThreadSanitizer" OFF)
option(DPEMS_FUZZ "Build the libFuzzer targets of the file parsers (clang)" OFF)
set(DPEMS_WERROR ON CACHE BOOL "Treat warnings as errors on the project's own targets")

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

# --- the library: an INTERFACE target, exported as dpems::dpems -------------------------------
add_library(dpems INTERFACE)
add_library(dpems::dpems ALIAS dpems)
target_compile_features(dpems INTERFACE cxx_std_20)
target_include_directories(dpems INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(dpems INTERFACE Eigen3::Eigen Threads::Threads)

# Opt-in flags that let GCC vectorise the DP inner loop (see docs/performance.md). Users link
# dpems::fast in addition to dpems::dpems if they want them; nothing is forced on them.
add_library(dpems_fast INTERFACE)
add_library(dpems::fast ALIAS dpems_fast)
target_compile_options(dpems_fast INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno -fno-trapping-math>)
set_target_properties(dpems_fast PROPERTIES EXPORT_NAME fast)

install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS dpems dpems_fast EXPORT dpemsTargets)
install(EXPORT dpemsTargets NAMESPACE dpems:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/dpems)
configure_package_config_file(cmake/dpemsConfig.cmake.in
  ${PROJECT_BINARY_DIR}/dpemsConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/dpems)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/dpemsConfigVersion.cmake
  COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/dpemsConfig.cmake ${PROJECT_BINARY_DIR}/dpemsConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/dpems)
install(DIRECTORY data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/dpems/data)

# --- the project's own targets: warnings, -Werror and sanitizers live here only ----------------
if(DPEMS_BUILD_TESTS OR DPEMS_BUILD_EXAMPLES OR DPEMS_BUILD_BENCHMARKS OR DPEMS_FUZZ)
  add_library(dpems_dev INTERFACE)
  target_link_libraries(dpems_dev INTERFACE dpems::dpems dpems::fast)
  target_compile_options(dpems_dev INTERFACE -Wall -Wextra -Wpedantic
    $<$<BOOL:${DPEMS_WERROR}>:-Werror>
    $<$<BOOL:${DPEMS_NATIVE}>:-march=native -mprefer-vector-width=512>)
  if(DPEMS_SANITIZE)
    target_compile_options(dpems_dev INTERFACE -fsanitize=address,undefined
      -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_link_options(dpems_dev INTERFACE -fsanitize=address,undefined)
  endif()
  if(DPEMS_TSAN)
    target_compile_options(dpems_dev INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
    target_link_options(dpems_dev INTERFACE -fsanitize=thread)
  endif()
  target_compile_definitions(dpems_dev INTERFACE DPEMS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

  # libmatio (Debian libmatio-dev) for the parts that read MATLAB files (<dpems/hev/mat.hpp>):
  # the study program and its tests; the header-only library itself does not need it.
  find_path(MATIO_INCLUDE_DIR matio.h)
  find_library(MATIO_LIBRARY matio)
  if(NOT MATIO_INCLUDE_DIR OR NOT MATIO_LIBRARY)
    message(FATAL_ERROR "dpems: expected libmatio (matio.h and libmatio) for the study program "
                        "and the tests, got none. Hint: run scripts/install-deps.sh "
                        "(apt-get install libmatio-dev), or configure with "
                        "-DDPEMS_BUILD_TESTS=OFF -DDPEMS_BUILD_EXAMPLES=OFF")
  endif()
  add_library(dpems_matio INTERFACE)
  target_include_directories(dpems_matio INTERFACE ${MATIO_INCLUDE_DIR})
  target_link_libraries(dpems_matio INTERFACE ${MATIO_LIBRARY})
endif()

if(DPEMS_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(DPEMS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(DPEMS_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

# --- the reference manual: Doxygen HTML of every public header (docs/Doxyfile.in) ------------
find_package(Doxygen QUIET)
if(DOXYGEN_FOUND)
  set(DPEMS_DOCS_OUT ${PROJECT_BINARY_DIR}/docs)
  configure_file(docs/Doxyfile.in ${DPEMS_DOCS_OUT}/Doxyfile @ONLY)
  add_custom_target(dpems_docs
    COMMAND ${CMAKE_COMMAND} -E make_directory ${DPEMS_DOCS_OUT}
    COMMAND ${DOXYGEN_EXECUTABLE} ${DPEMS_DOCS_OUT}/Doxyfile
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    COMMENT "Reference manual (warnings are errors): ${DPEMS_DOCS_OUT}/html/index.html"
    VERBATIM)
elseif(DPEMS_TOP_LEVEL)
  add_custom_target(dpems_docs
    COMMAND ${CMAKE_COMMAND} -E echo
            "dpems_docs: expected doxygen, got none. Hint: apt-get install doxygen"
    COMMAND ${CMAKE_COMMAND} -E false)
endif()
if(DPEMS_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
