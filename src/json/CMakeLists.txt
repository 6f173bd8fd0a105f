# Internal: the JSON form of the public report structs several modules write. It reads only public
# headers and links no module, so any module may link it without a cycle.
pipewall_private_include_root(json json_root)
add_library(pipewall_json STATIC report_json.cpp settings.cpp)
target_include_directories(pipewall_json PUBLIC ${json_root}
    ${PROJECT_SOURCE_DIR}/include ${PROJECT_BINARY_DIR}/include)
target_link_libraries(pipewall_json PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
    PRIVATE pipewall_warnings)
set_target_properties(pipewall_json PROPERTIES POSITION_INDEPENDENT_CODE ON)
