pipewall_add_tests(pipeline
    SOURCES config_test.cpp
    DEPS pipewall_pipeline)
