find_package(benchmark REQUIRED)
option(DPEMS_BENCHMARK_SMOKE_TEST "Run every benchmark once, briefly, from ctest" OFF)

add_executable(bench_dpems bench_interpolation.cpp bench_backward.cpp baseline.cpp
                           bench_models.cpp)
target_link_libraries(bench_dpems PRIVATE dpems_dev benchmark::benchmark benchmark::benchmark_main)
target_compile_definitions(bench_dpems PRIVATE DPEMS_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
target_include_directories(bench_dpems PRIVATE ${PROJECT_SOURCE_DIR}/examples)  # phev_study/studies.hpp

if(DPEMS_BUILD_TESTS AND DPEMS_BENCHMARK_SMOKE_TEST)
  # Smoke mode: every benchmark once with 2 stages, so that they cannot rot. Never a timing test.
  add_test(NAME "benchmarks: smoke run" COMMAND bench_dpems --benchmark_min_time=0.01)
  set_tests_properties("benchmarks: smoke run" PROPERTIES ENVIRONMENT "DPEMS_BENCH_STAGES=2"
                       TIMEOUT 900 RUN_SERIAL TRUE)
endif()
