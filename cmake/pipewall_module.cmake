# One static library per module of src/ (io, filters, measure, ...): a module's heavy third-party
# headers (PCL, Embree, OpenMesh, OpenImageIO) stay private to it, and its tests link only it.
#
# A module sees only its own src/<name>/, spelled "<name>/...": its private include root is a
# folder of the build tree holding one link, <name> -> src/<name>. Another module's detail/ header
# does not resolve there, so including one is a compile error; what modules share privately lives
# in the internal core target (src/core/, "core/...").
function(pipewall_private_include_root name out_var)
    set(root ${PROJECT_BINARY_DIR}/private_include/${name})
    if(NOT IS_SYMLINK ${root}/${name})
        file(MAKE_DIRECTORY ${root})
        file(CREATE_LINK ${PROJECT_SOURCE_DIR}/src/${name} ${root}/${name} SYMBOLIC)
    endif()
    set(${out_var} ${root} PARENT_SCOPE)
endfunction()

function(pipewall_add_module name)
    cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
    pipewall_private_include_root(${name} private_root)
    add_library(pipewall_${name} STATIC ${ARG_SOURCES})
    target_compile_features(pipewall_${name} PUBLIC cxx_std_17)
    target_include_directories(pipewall_${name}
        PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
               $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
               $<INSTALL_INTERFACE:include>
        PRIVATE ${private_root})
    target_link_libraries(pipewall_${name}
        PUBLIC Eigen3::Eigen ${ARG_PUBLIC_DEPS}
        PRIVATE pipewall_warnings pipewall_core ${ARG_PRIVATE_DEPS})
    set_target_properties(pipewall_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

# One GoogleTest executable per module: pipewall_<name>_tests. The tests named in SERIAL (real-time
# ones, which count frames sent at a fixed rate) run alone (ctest RUN_SERIAL): beside other tests
# on a busy 2-core machine their senders miss periods.
function(pipewall_add_tests name)
    cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;SERIAL" ${ARGN})
    add_executable(pipewall_${name}_tests ${ARG_SOURCES})
    target_link_libraries(pipewall_${name}_tests PRIVATE ${ARG_DEPS} pipewall_test_support
        GTest::gtest_main pipewall_warnings)
    if(NOT ARG_SERIAL)
        gtest_discover_tests(pipewall_${name}_tests DISCOVERY_TIMEOUT 120 PROPERTIES LABELS ${name})
        return()
    endif()
    list(JOIN ARG_SERIAL ":" serial)
    gtest_discover_tests(pipewall_${name}_tests DISCOVERY_TIMEOUT 120 TEST_FILTER "-${serial}"
        PROPERTIES LABELS ${name})
    gtest_discover_tests(pipewall_${name}_tests DISCOVERY_TIMEOUT 120 TEST_FILTER "${serial}"
        PROPERTIES LABELS ${name} RUN_SERIAL TRUE)
endfunction()
