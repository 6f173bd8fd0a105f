#include "io/detail/binary.h"

#include <cerrno>

#include "pipewall/error.h"

namespace pipewall::detail {

FileWriter::FileWriter(const std::string& path, std::string reported_path)
    : reported_path_(std::move(reported_path)) {
    file_ = std::fopen(path.c_str(), "wb");
    if (file_ == nullptr) {
        throw IoError(reported_path_ + ": cannot create file: " + std::strerror(errno));
    }
}

FileWriter::~FileWriter() {
    if (file_ != nullptr) std::fclose(file_);
}

void FileWriter::Write(const void* data, std::size_t size) {
    if (size > 0 && std::fwrite(data, 1, size, file_) != size) Fail(errno);
}

void FileWriter::Close() {
    if (file_ == nullptr) return;
    std::FILE* file = file_;
    file_ = nullptr;
    if (std::fclose(file) != 0) Fail(errno);
}

void FileWriter::Fail(int error) {
    throw IoError(reported_path_ + ": cannot write file: " + std::strerror(error));
}

void WritePointRecords(FileWriter& out, const std::vector<Eigen::Vector3f>& points,
                       const std::vector<Eigen::Vector3f>& normals) {
    static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float), "Vector3f must be packed");
    if (normals.empty()) {
        out.Write(points.data(), points.size() * sizeof(Eigen::Vector3f));
        return;
    }
    // Interleave in chunks so that a 20-million-point cloud needs no second full copy.
    constexpr std::size_t kChunk = 1 << 16;
    std::vector<float> buffer;
    buffer.reserve(6 * kChunk);
    for (std::size_t begin = 0; begin < points.size(); begin += kChunk) {
        const std::size_t end = std::min(points.size(), begin + kChunk);
        buffer.clear();
        for (std::size_t i = begin; i < end; ++i) {
            buffer.insert(buffer.end(), points[i].data(), points[i].data() + 3);
            buffer.insert(buffer.end(), normals[i].data(), normals[i].data() + 3);
        }
        out.Write(buffer.data(), buffer.size() * sizeof(float));
    }
}

}  // namespace pipewall::detail
