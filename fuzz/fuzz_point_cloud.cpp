// libFuzzer target: the point-cloud readers (PLY, PCD, XYZ, CSV) on arbitrary bytes. Every
// rejection must be a pipewall::Error; anything else (a crash, a sanitizer report, another
// exception, a read out of bounds) is a finding. The format is set at compile time
// (PIPEWALL_FUZZ_EXTENSION), one target per reader.
#include <cstdint>
#include <string_view>

#include "fuzz_support.h"
#include "pipewall/error.h"
#include "pipewall/io/point_cloud_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string path = pipewall::fuzz::AsFile(data, size, PIPEWALL_FUZZ_EXTENSION);
    try {
        pipewall::ReadPlacedPointCloud(path);
    } catch (const pipewall::Error&) {
    }
    // A depth camera's PCD keeps its grid through a reader path of its own.
    if (std::string_view(PIPEWALL_FUZZ_EXTENSION) == ".pcd") {
        try {
            pipewall::ReadOrganizedPointCloud(path);
        } catch (const pipewall::Error&) {
        }
    }
    return 0;
}
