// libFuzzer target: the thickness-map EXR reader (OpenEXR underneath) on arbitrary bytes.
// The memory limit is libFuzzer's own RSS limit's share: a header claiming more is refused by
// ReadThicknessExr, not allocated.
#include <cstdint>

#include "fuzz_support.h"
#include "pipewall/error.h"
#include "pipewall/map/map_image_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string path = pipewall::fuzz::AsFile(data, size, ".exr");
    try {
        pipewall::ReadThicknessExr(path, /*memory_limit_gib=*/0.5);
    } catch (const pipewall::Error&) {
    }
    return 0;
}
