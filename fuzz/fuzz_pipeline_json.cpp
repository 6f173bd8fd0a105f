// libFuzzer target: the pipeline JSON loader. The bytes are read once as a config file and once
// line by line as `--set key=value` overrides of the defaults; rejections must be ConfigError or
// IoError, never nlohmann's exceptions.
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_support.h"
#include "pipewall/error.h"
#include "pipewall/pipeline/pipeline.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string path = pipewall::fuzz::AsFile(data, size, ".json");
    try {
        pipewall::PipelineConfigJson(pipewall::LoadPipelineConfig(path, {}));
    } catch (const pipewall::Error&) {
    }
    std::vector<std::string> overrides;
    std::string line;
    for (std::size_t i = 0; i < size && overrides.size() < 8; ++i) {
        if (data[i] == '\n') {
            overrides.push_back(line);
            line.clear();
        } else {
            line += static_cast<char>(data[i]);
        }
    }
    overrides.push_back(line);
    try {
        pipewall::LoadPipelineConfig("", overrides);
    } catch (const pipewall::Error&) {
    }
    return 0;
}
