# Runs the real `pipewall` executable for each scan, as a batch does.
pipewall_add_tests(batch
    SOURCES batch_test.cpp batch_settings_test.cpp
    DEPS pipewall_batch pipewall_synth pipewall_io pipewall_map nlohmann_json::nlohmann_json)
target_compile_definitions(pipewall_batch_tests PRIVATE PIPEWALL_CLI_PATH="$<TARGET_FILE:pipewall_cli>")
add_dependencies(pipewall_batch_tests pipewall_cli)
