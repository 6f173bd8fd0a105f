#include "pipewall/io/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "pipewall/error.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

// The temporary keeps the final extension so that writers choosing a format by extension
// (OpenImageIO, the PLY/PCD writers) still pick the right one.
std::string TemporaryPathFor(const std::string& path) {
    static std::atomic<unsigned> counter{0};
    const fs::path final_path(path);
    const std::string stem = final_path.stem().string();
    const std::string tag = ".tmp" + std::to_string(::getpid()) + "_" + std::to_string(counter++);
    return (final_path.parent_path() / ("." + stem + tag + final_path.extension().string()))
        .string();
}

void RemoveQuietly(const std::string& path) {
    std::error_code ignored;
    fs::remove(path, ignored);
}

std::string WriteToTemporary(const std::string& path,
                             const std::function<void(const std::string&)>& write) {
    const std::string temporary = TemporaryPathFor(path);
    try {
        write(temporary);
    } catch (...) {
        RemoveQuietly(temporary);
        throw;
    }
    if (!fs::exists(temporary)) {
        throw IoError(path + ": writer produced no file");
    }
    return temporary;
}

void RenameInto(const std::string& temporary, const std::string& path) {
    std::error_code error;
    fs::rename(temporary, path, error);
    if (error) {
        RemoveQuietly(temporary);
        throw IoError(path + ": cannot move the finished file into place: " + error.message());
    }
}

void WriteString(const std::string& path, const std::string& content) {
    std::ofstream out(path, std::ios::binary);
    out << content;
    out.close();
    if (!out) throw IoError(path + ": cannot write file");
}

}  // namespace

void WriteFileAtomically(const std::string& path,
                         const std::function<void(const std::string&)>& write) {
    RenameInto(WriteToTemporary(path, write), path);
}

void WriteTextFileAtomically(const std::string& path, const std::string& content) {
    WriteFileAtomically(path, [&](const std::string& tmp) { WriteString(tmp, content); });
}

OutputTransaction::~OutputTransaction() {
    for (const auto& s : staged_) RemoveQuietly(s.temporary_path);
}

void OutputTransaction::Stage(const std::string& path,
                              const std::function<void(const std::string&)>& write) {
    staged_.push_back({WriteToTemporary(path, write), path});
}

void OutputTransaction::StageText(const std::string& path, const std::string& content) {
    Stage(path, [&](const std::string& tmp) { WriteString(tmp, content); });
}

void OutputTransaction::Commit() {
    for (const auto& s : staged_) RenameInto(s.temporary_path, s.final_path);
    staged_.clear();
}

}  // namespace pipewall
