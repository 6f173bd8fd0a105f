// libFuzzer target: the mesh readers (PLY with faces, OBJ, STL) on arbitrary bytes; the format is
// set at compile time (PIPEWALL_FUZZ_EXTENSION). Rejections must be pipewall::Error.
#include <cstdint>

#include "fuzz_support.h"
#include "pipewall/error.h"
#include "pipewall/io/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string path = pipewall::fuzz::AsFile(data, size, PIPEWALL_FUZZ_EXTENSION);
    try {
        pipewall::ProbeGeometryKind(path);
        pipewall::ReadMesh(path);
    } catch (const pipewall::Error&) {
    }
    return 0;
}
