pipewall_add_tests(frame
    SOURCES pipe_frame_test.cpp
    DEPS pipewall_frame pipewall_synth pipewall_io)
