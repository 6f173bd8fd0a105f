pipewall_add_tests(stream
    SOURCES frame_test.cpp organized_filters_test.cpp frame_codec_test.cpp stream_test.cpp
    DEPS pipewall_stream pipewall_filters PkgConfig::PIPEWALL_ZMQ)
