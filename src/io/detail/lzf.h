#pragma once

#include <cstddef>

namespace pipewall::detail {

/// Decompresses LZF data (the codec of PCL's binary_compressed PCD encoding) into `output`.
/// Returns the number of bytes written, or 0 when the input is corrupt or does not fit in
/// `output_size` bytes; never reads or writes out of bounds.
std::size_t LzfDecompress(const unsigned char* input, std::size_t input_size, unsigned char* output,
                          std::size_t output_size);

}  // namespace pipewall::detail
