#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace pipewall::detail {

/// A whole file mapped read-only into memory, so that parsers see one bounds-checked byte range
/// and big binary scans are read without copies. Throws IoError naming `path` when the file is
/// missing, is not a regular file or cannot be mapped. An empty file gives an empty view.
class MappedFile {
   public:
    explicit MappedFile(const std::string& path);
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;
    ~MappedFile();

    std::string_view bytes() const { return {data_, size_}; }

   private:
    const char* data_ = nullptr;
    std::size_t size_ = 0;
};

}  // namespace pipewall::detail
