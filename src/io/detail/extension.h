#pragma once

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <string>

namespace pipewall::detail {

/// The extension of `path` with its dot, lower-cased (".PLY" -> ".ply"), or "" when none.
inline std::string LowercaseExtension(const std::string& path) {
    std::string extension = std::filesystem::path(path).extension().string();
    std::transform(extension.begin(), extension.end(), extension.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return extension;
}

}  // namespace pipewall::detail
