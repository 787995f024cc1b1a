# libFuzzer targets (clang only): -DDPEMS_FUZZ=ON. scripts/run-tests.sh runs each for a bounded
# time with a seed corpus made from the repository's data files.
set(DPEMS_FUZZ_NAMES csv cycle engine motor battery battery_by_temp)
set(i 0)
foreach(name IN LISTS DPEMS_FUZZ_NAMES)
  add_executable(fuzz_${name} fuzz_parsers.cpp)
  target_link_libraries(fuzz_${name} PRIVATE dpems_dev)
  target_compile_definitions(fuzz_${name} PRIVATE DPEMS_FUZZ_TARGET=${i})
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined
                         -fno-sanitize-recover=all)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  math(EXPR i "${i} + 1")
endforeach()

# phev_study's argument parser (CLI11): arguments one per line; seeds in seeds/args/
add_executable(fuzz_args fuzz_args.cpp)
target_link_libraries(fuzz_args PRIVATE dpems_dev)
target_include_directories(fuzz_args PRIVATE ${PROJECT_SOURCE_DIR}/examples)
target_compile_options(fuzz_args PRIVATE -fsanitize=fuzzer,address,undefined
                       -fno-sanitize-recover=all)
target_link_options(fuzz_args PRIVATE -fsanitize=fuzzer,address,undefined)
