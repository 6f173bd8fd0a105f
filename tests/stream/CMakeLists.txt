pipewall_add_tests(stream
    SOURCES frame_test.cpp organized_filters_test.cpp frame_codec_test.cpp stream_test.cpp
            stream_output_test.cpp
    DEPS pipewall_stream pipewall_filters pipewall_io PkgConfig::PIPEWALL_ZMQ)
