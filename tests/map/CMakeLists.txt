pipewall_add_tests(map
    SOURCES
        thickness_map_test.cpp
        hole_filling_test.cpp
        compare_test.cpp
        compare_settings_test.cpp
        crop_map_test.cpp
        resample_map_test.cpp
        map_image_io_test.cpp
        metal_loss_test.cpp
        coverage_test.cpp
    DEPS pipewall_map OpenImageIO::OpenImageIO nlohmann_json::nlohmann_json)
