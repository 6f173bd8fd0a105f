# Drives the real `pipewall` executable: exit codes, messages and the no-partial-output rule.
add_executable(pipewall_cli_tests cli_test.cpp)
target_link_libraries(pipewall_cli_tests PRIVATE pipewall::pipewall pipewall_test_support
    nlohmann_json::nlohmann_json GTest::gtest_main pipewall_warnings)
target_compile_definitions(pipewall_cli_tests PRIVATE PIPEWALL_CLI_PATH="$<TARGET_FILE:pipewall_cli>"
    PIPEWALL_README_PATH="${PROJECT_SOURCE_DIR}/README.md")
add_dependencies(pipewall_cli_tests pipewall_cli)
# The CURVE stream test runs five real-time processes at 30 fps: alone, so that no test beside
# it takes their cores (beside other tests on a busy 2-core machine its senders missed periods).
set(_pipewall_cli_realtime Cli.StreamRecordAndReplayOverCurve)
gtest_discover_tests(pipewall_cli_tests DISCOVERY_TIMEOUT 120 TEST_FILTER "-${_pipewall_cli_realtime}"
    PROPERTIES LABELS cli)
gtest_discover_tests(pipewall_cli_tests DISCOVERY_TIMEOUT 120 TEST_FILTER "${_pipewall_cli_realtime}"
    PROPERTIES LABELS cli RUN_SERIAL TRUE)
# The command line's own settings flags (cli/setting_flags.cpp) against the library's loaders,
# without the executable.
add_executable(pipewall_cli_unit_tests setting_flags_test.cpp
    ${PROJECT_SOURCE_DIR}/cli/setting_flags.cpp)
target_include_directories(pipewall_cli_unit_tests PRIVATE ${PROJECT_SOURCE_DIR}/cli)
target_link_libraries(pipewall_cli_unit_tests PRIVATE pipewall::pipewall CLI11::CLI11
    nlohmann_json::nlohmann_json pipewall_test_support GTest::gtest_main pipewall_warnings)
gtest_discover_tests(pipewall_cli_unit_tests DISCOVERY_TIMEOUT 120 PROPERTIES LABELS cli)
