#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

// The readers swap bytes only for big-endian files and the writers emit the host's floats as
// little-endian data, so both assume a little-endian host.
#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "pipewall's binary geometry I/O assumes a little-endian host"
#endif

namespace pipewall::detail {

/// Reads a T stored at `p` (any alignment), reversing its bytes when `swap`.
template <typename T>
T Load(const char* p, bool swap) {
    char bytes[sizeof(T)];
    std::memcpy(bytes, p, sizeof(T));
    if (swap) std::reverse(bytes, bytes + sizeof(T));
    T value;
    std::memcpy(&value, bytes, sizeof(T));
    return value;
}

/// A binary output file written through stdio, every failure turned into an IoError naming
/// `reported_path` (the final name, not the temporary one WriteFileAtomically hands out).
class FileWriter {
   public:
    FileWriter(const std::string& path, std::string reported_path);
    FileWriter(const FileWriter&) = delete;
    FileWriter& operator=(const FileWriter&) = delete;
    ~FileWriter();

    void Write(const void* data, std::size_t size);
    void Write(const std::string& text) { Write(text.data(), text.size()); }
    /// Flushes and closes; throws when any earlier write or the close failed.
    void Close();

   private:
    [[noreturn]] void Fail(int error);

    std::FILE* file_ = nullptr;
    std::string reported_path_;
};

/// Writes float x y z records, or x y z nx ny nz when `normals` is not empty (one per point).
void WritePointRecords(FileWriter& out, const std::vector<Eigen::Vector3f>& points,
                       const std::vector<Eigen::Vector3f>& normals);

}  // namespace pipewall::detail
