pipewall_add_tests(synth
    SOURCES synth_test.cpp
    DEPS pipewall_synth TBB::tbb)
