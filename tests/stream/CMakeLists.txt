pipewall_add_tests(stream
    SOURCES frame_test.cpp organized_filters_test.cpp frame_codec_test.cpp stream_test.cpp
            stream_output_test.cpp stream_settings_test.cpp filter_sweep_settings_test.cpp
            serial_tbb_under_tsan.cpp
    DEPS pipewall_stream pipewall_reference pipewall_filters pipewall_io PkgConfig::PIPEWALL_ZMQ
        TBB::tbb nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO
    SERIAL StreamLoopback.AFloodOfHostileMessagesDoesNotStopGenuineCameras
           StreamOutput.ASubscriberGetsEveryInstantAsMergedAndARecordingReplaysIt)
# The Kinect source against libfreenect's fakenect playback (FAKENECT_LIBRARY_DIR, tests/).
if(PIPEWALL_WITH_FREENECT)
    add_executable(pipewall_kinect_tests kinect_test.cpp)
    target_link_libraries(pipewall_kinect_tests PRIVATE pipewall_stream pipewall_test_support
        GTest::gtest_main pipewall_warnings)
    gtest_discover_tests(pipewall_kinect_tests DISCOVERY_TIMEOUT 120
        PROPERTIES LABELS stream ENVIRONMENT "LD_LIBRARY_PATH=${FAKENECT_LIBRARY_DIR}")
endif()
