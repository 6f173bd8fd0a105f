# libFuzzer targets for every reader and decoder (PIPEWALL_BUILD_FUZZERS; clang-14 and
# libclang-rt-14-dev). The project is compiled with -fsanitize=fuzzer-no-link for coverage
# (cmake/pipewall_warnings.cmake); each target links libFuzzer's main. `.ci/sanitize.sh` runs them.
set(fuzz_corpus_dir ${CMAKE_CURRENT_BINARY_DIR}/corpus)

function(pipewall_add_fuzzer name source extension)
    add_executable(pipewall_fuzz_${name} ${source})
    target_include_directories(pipewall_fuzz_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(pipewall_fuzz_${name} PRIVATE ${ARGN} pipewall_warnings)
    target_link_options(pipewall_fuzz_${name} PRIVATE -fsanitize=fuzzer)
    if(extension)
        target_compile_definitions(pipewall_fuzz_${name} PRIVATE PIPEWALL_FUZZ_EXTENSION="${extension}")
    endif()
    # Every input that once crashed stays a test: fuzz/regressions/<name>/, replayed with the
    # seed corpus (-runs=0 executes each input once).
    set(inputs ${fuzz_corpus_dir}/${name})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
        list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
    endif()
    file(MAKE_DIRECTORY ${fuzz_corpus_dir}/${name})
    add_test(NAME Fuzz.${name}.SeedsAndRegressions COMMAND pipewall_fuzz_${name} -runs=0 ${inputs})
    set_tests_properties(Fuzz.${name}.SeedsAndRegressions PROPERTIES LABELS fuzz)
    set(pipewall_fuzzers ${pipewall_fuzzers} ${name} PARENT_SCOPE)
endfunction()

pipewall_add_fuzzer(ply fuzz_point_cloud.cpp ".ply" pipewall_io)
pipewall_add_fuzzer(ply_mesh fuzz_mesh.cpp ".ply" pipewall_io)
pipewall_add_fuzzer(pcd fuzz_point_cloud.cpp ".pcd" pipewall_io)
pipewall_add_fuzzer(obj fuzz_mesh.cpp ".obj" pipewall_io)
pipewall_add_fuzzer(stl fuzz_mesh.cpp ".stl" pipewall_io)
pipewall_add_fuzzer(xyz fuzz_point_cloud.cpp ".xyz" pipewall_io)
pipewall_add_fuzzer(csv fuzz_point_cloud.cpp ".csv" pipewall_io)
pipewall_add_fuzzer(exr_map fuzz_exr_map.cpp "" pipewall_map)
pipewall_add_fuzzer(pipeline_json fuzz_pipeline_json.cpp "" pipewall_pipeline)
pipewall_add_fuzzer(decode_frame fuzz_decode_frame.cpp "" pipewall_stream)
pipewall_add_fuzzer(merger fuzz_merger.cpp "" pipewall_stream)

# The seed corpus: small files written by pipewall's own writers and encoders, and the first
# 64 KiB of every sample and real test file of a matching format (tests/data/real is unpacked
# into the build tree at configure time by tests/CMakeLists.txt).
add_executable(pipewall_fuzz_seeds make_seeds.cpp)
target_link_libraries(pipewall_fuzz_seeds PRIVATE pipewall_io pipewall_map pipewall_stream
    pipewall_pipeline pipewall_synth pipewall_warnings)
add_custom_command(OUTPUT ${fuzz_corpus_dir}/.made
    COMMAND pipewall_fuzz_seeds ${fuzz_corpus_dir} ${PROJECT_SOURCE_DIR}/samples
            ${PROJECT_BINARY_DIR}/tests/data/real
    COMMAND ${CMAKE_COMMAND} -E touch ${fuzz_corpus_dir}/.made
    DEPENDS pipewall_fuzz_seeds
    COMMENT "fuzz seed corpus")
add_custom_target(pipewall_fuzz_corpus ALL DEPENDS ${fuzz_corpus_dir}/.made)
string(REPLACE ";" " " pipewall_fuzzers_text "${pipewall_fuzzers}")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/fuzzers.txt "${pipewall_fuzzers_text}\n")
