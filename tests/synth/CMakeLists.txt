pipewall_add_tests(synth
    SOURCES synth_test.cpp synth_output_test.cpp synth_settings_test.cpp
    DEPS pipewall_synth pipewall_io pipewall_map TBB::tbb nlohmann_json::nlohmann_json)
