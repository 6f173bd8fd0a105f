add_executable(pipewall_cli main.cpp run_command.cpp config_command.cpp synth_command.cpp compare_command.cpp
    filter_sweep_command.cpp stream_command.cpp stream_record_command.cpp
    sweep_command.cpp batch_command.cpp report_command.cpp setting_flags.cpp)
set_target_properties(pipewall_cli PROPERTIES OUTPUT_NAME pipewall)
# pipewall_reference: PCL's filters for `stream send --pcl` and `filter-sweep`.
target_link_libraries(pipewall_cli PRIVATE pipewall::pipewall pipewall_reference CLI11::CLI11 nlohmann_json::nlohmann_json
    pipewall_warnings)
