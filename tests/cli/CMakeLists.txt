# Drives the real `pipewall` executable: exit codes, messages and the no-partial-output rule.
add_executable(pipewall_cli_tests cli_test.cpp)
target_link_libraries(pipewall_cli_tests PRIVATE pipewall::pipewall pipewall_test_support
    nlohmann_json::nlohmann_json GTest::gtest_main pipewall_warnings)
target_compile_definitions(pipewall_cli_tests PRIVATE PIPEWALL_CLI_PATH="$<TARGET_FILE:pipewall_cli>"
    PIPEWALL_README_PATH="${PROJECT_SOURCE_DIR}/README.md")
add_dependencies(pipewall_cli_tests pipewall_cli)
gtest_discover_tests(pipewall_cli_tests DISCOVERY_TIMEOUT 120 PROPERTIES LABELS cli)
