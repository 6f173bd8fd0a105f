#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace pipewall::fuzz {

/// The fuzzer's bytes as a file with extension `extension` (the readers choose the format by
/// it), rewritten for every input; one path per process, so parallel fuzzers do not collide.
inline std::string AsFile(const std::uint8_t* data, std::size_t size, const std::string& extension) {
    static const std::string stem = (std::filesystem::temp_directory_path() /
                                     ("pipewall_fuzz_" + std::to_string(::getpid())))
                                        .string();
    const std::string path = stem + extension;
    std::ofstream(path, std::ios::binary | std::ios::trunc)
        .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    return path;
}

}  // namespace pipewall::fuzz
