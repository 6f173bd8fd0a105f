pipewall_add_tests(pipeline
    SOURCES config_test.cpp pipeline_test.cpp real_scan_test.cpp uncertainty_test.cpp
    DEPS pipewall_pipeline pipewall_synth pipewall_io nlohmann_json::nlohmann_json)
