pipewall_add_tests(sweep
    SOURCES sweep_test.cpp sweep_settings_test.cpp
    DEPS pipewall_sweep nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO)
