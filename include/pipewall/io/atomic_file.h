#pragma once

#include <functional>
#include <mutex>
#include <string>
#include <vector>

namespace pipewall {

/// Creates `dir`, the folder outputs go to, and its missing parents; a folder there already is
/// fine. Throws IoError "<dir>: cannot create output directory: <reason>" when it cannot, also
/// when `dir` or a parent is a file, where the first output staged would fail naming itself.
void CreateOutputDirectory(const std::string& dir);

/// Writes `path` atomically: `write` receives a temporary path in the same directory, and the
/// temporary file is flushed to disk and renamed onto `path` only if `write` returns normally. On
/// any exception the temporary is removed and the exception propagates, so a failed run leaves no
/// partial file. Throws IoError naming `path` when the rename fails, `path` is a directory or
/// `write` produced no file.
void WriteFileAtomically(const std::string& path,
                         const std::function<void(const std::string& temporary_path)>& write);

/// Same, for content produced as a string (JSON, CSV).
void WriteTextFileAtomically(const std::string& path, const std::string& content);

/// Makes SIGINT, SIGTERM and SIGHUP remove the temporaries of the outputs being written (by the
/// functions above and OutputTransaction, up to 128 at once) before the process dies of that
/// signal. Call once, early in main; a program that handles these signals itself should not.
void RemoveTemporariesOnSignals();

/// A set of output files that appear together or not at all: each Stage() call writes its file
/// under a temporary name and flushes it to disk; Commit() moves them all into place. If the
/// object is destroyed without Commit() (an exception unwound the run), every staged temporary is
/// removed and nothing in the output folder has changed. Stage() and StageText() may be called
/// from several threads at once (each write runs on its caller's thread); RemoveStale(), Commit()
/// and destruction must come after every Stage() call has returned.
class OutputTransaction {
   public:
    OutputTransaction() = default;
    OutputTransaction(const OutputTransaction&) = delete;
    OutputTransaction& operator=(const OutputTransaction&) = delete;
    ~OutputTransaction();

    void Stage(const std::string& path,
               const std::function<void(const std::string& temporary_path)>& write);
    void StageText(const std::string& path, const std::string& content);
    /// At Commit, removes `path` if it exists and is not staged: an output an earlier run wrote
    /// and this one does not, which must not pass for one of this run's.
    void RemoveStale(const std::string& path);
    /// Checks first that no output path is a directory (IoError naming it), then moves every
    /// existing output aside, the staged files into place, flushes the directories and deletes
    /// what was moved aside. A failing step puts the old files back: the folder holds all the old
    /// outputs or all the new ones. SIGINT, SIGTERM and SIGHUP wait until it has finished.
    void Commit();

   private:
    struct Staged {
        std::string temporary_path;
        std::string final_path;
        int slot = -1;  ///< in the table of temporaries removed on a signal
    };
    std::mutex staged_mutex_;  ///< guards staged_ against concurrent Stage() calls
    std::vector<Staged> staged_;
    std::vector<std::string> stale_;
};

}  // namespace pipewall
