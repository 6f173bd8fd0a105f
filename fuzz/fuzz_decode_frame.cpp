// libFuzzer target: DecodeFrame on arbitrary messages, with and without back-projection. Every
// malformed message must be an IoError; it must never read out of bounds.
#include <cstdint>

#include "pipewall/error.h"
#include "pipewall/stream/frame_codec.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    pipewall::DecodedFrame decoded;
    for (bool back_project : {false, true}) {
        try {
            pipewall::DecodeFrame(data, size, decoded, back_project);
        } catch (const pipewall::IoError&) {
        }
    }
    return 0;
}
