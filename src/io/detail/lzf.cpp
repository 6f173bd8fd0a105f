#include "io/detail/lzf.h"

#include <cstring>

namespace pipewall::detail {

// LZF (Marc Lehmann's liblzf) stream: a control byte below 32 starts a literal run of
// control + 1 bytes; otherwise the top 3 bits are a length (7 = extended by the next byte) and
// the low 5 bits plus the next byte an offset back into the output.
std::size_t LzfDecompress(const unsigned char* input, std::size_t input_size, unsigned char* output,
                          std::size_t output_size) {
    const unsigned char* in = input;
    const unsigned char* const in_end = input + input_size;
    unsigned char* out = output;
    unsigned char* const out_end = output + output_size;
    while (in < in_end) {
        const unsigned control = *in++;
        if (control < 32) {
            const std::size_t length = control + 1;
            if (static_cast<std::size_t>(in_end - in) < length ||
                static_cast<std::size_t>(out_end - out) < length) {
                return 0;
            }
            std::memcpy(out, in, length);
            in += length;
            out += length;
            continue;
        }
        std::size_t length = control >> 5;
        std::size_t back = (control & 0x1f) << 8;
        if (length == 7) {
            if (in >= in_end) return 0;
            length += *in++;
        }
        if (in >= in_end) return 0;
        back += *in++;
        length += 2;
        if (static_cast<std::size_t>(out - output) < back + 1 ||
            static_cast<std::size_t>(out_end - out) < length) {
            return 0;
        }
        // The reference may overlap the bytes being written (runs), so copy byte by byte.
        const unsigned char* reference = out - back - 1;
        for (std::size_t k = 0; k < length; ++k) *out++ = *reference++;
    }
    return static_cast<std::size_t>(out - output);
}

}  // namespace pipewall::detail
