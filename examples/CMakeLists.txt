add_executable(phev_study phev_study/main.cpp)
target_link_libraries(phev_study PRIVATE dpems_dev dpems_matio)
# CLI11 (libcli11-dev) and nlohmann-json (nlohmann-json3-dev) are header-only Debian packages in
# /usr/include; scripts/install-deps.sh installs them
target_compile_definitions(phev_study PRIVATE DPEMS_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

add_executable(example_one_state one_state.cpp)
target_link_libraries(example_one_state PRIVATE dpems_dev)
add_executable(example_two_state two_state.cpp)
target_link_libraries(example_two_state PRIVATE dpems_dev)
add_executable(quick_start quick_start.cpp)
target_link_libraries(quick_start PRIVATE dpems_dev)
add_executable(tutorial_own_model tutorial_own_model.cpp)
target_link_libraries(tutorial_own_model PRIVATE dpems_dev)
