# One static library per module of src/ (io, filters, measure, ...): a module's heavy third-party
# headers (PCL, Embree, OpenMesh, OpenImageIO) stay private to it, and its tests link only it.
function(pipewall_add_module name)
    cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
    add_library(pipewall_${name} STATIC ${ARG_SOURCES})
    target_compile_features(pipewall_${name} PUBLIC cxx_std_17)
    target_include_directories(pipewall_${name}
        PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
               $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
               $<INSTALL_INTERFACE:include>
        PRIVATE ${PROJECT_SOURCE_DIR}/src)
    target_link_libraries(pipewall_${name}
        PUBLIC Eigen3::Eigen ${ARG_PUBLIC_DEPS}
        PRIVATE pipewall_warnings ${ARG_PRIVATE_DEPS})
    set_target_properties(pipewall_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

# One GoogleTest executable per module: pipewall_<name>_tests.
function(pipewall_add_tests name)
    cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
    add_executable(pipewall_${name}_tests ${ARG_SOURCES})
    target_link_libraries(pipewall_${name}_tests PRIVATE ${ARG_DEPS} pipewall_test_support
        GTest::gtest_main pipewall_warnings)
    gtest_discover_tests(pipewall_${name}_tests DISCOVERY_TIMEOUT 120 PROPERTIES LABELS ${name})
endfunction()
