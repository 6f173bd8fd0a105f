#pragma once

#include <functional>
#include <string>
#include <vector>

namespace pipewall {

/// Writes `path` atomically: `write` receives a temporary path in the same directory, and the
/// temporary file is renamed onto `path` only if `write` returns normally. On any exception the
/// temporary is removed and the exception propagates, so a failed run leaves no partial file.
/// Throws IoError naming `path` when the rename fails or `write` produced no file.
void WriteFileAtomically(const std::string& path,
                         const std::function<void(const std::string& temporary_path)>& write);

/// Same, for content produced as a string (JSON, CSV).
void WriteTextFileAtomically(const std::string& path, const std::string& content);

/// A set of output files that appear together or not at all: each Stage() call writes its file
/// under a temporary name; Commit() renames them all into place. If the object is destroyed
/// without Commit() (an exception unwound the run), every staged temporary is removed.
class OutputTransaction {
   public:
    OutputTransaction() = default;
    OutputTransaction(const OutputTransaction&) = delete;
    OutputTransaction& operator=(const OutputTransaction&) = delete;
    ~OutputTransaction();

    void Stage(const std::string& path,
               const std::function<void(const std::string& temporary_path)>& write);
    void StageText(const std::string& path, const std::string& content);
    void Commit();

   private:
    struct Staged {
        std::string temporary_path;
        std::string final_path;
    };
    std::vector<Staged> staged_;
};

}  // namespace pipewall
