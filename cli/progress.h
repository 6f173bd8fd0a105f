#pragma once

#include <cstdio>
#include <string>
#include <utility>
#include <unistd.h>

namespace pipewall::cli {

/// A one-line progress display on stderr, drawn only when stderr is a terminal so that logs and
/// CI stay quiet.
class TerminalProgress {
   public:
    TerminalProgress() : enabled_(::isatty(STDERR_FILENO) == 1) {}
    ~TerminalProgress() {
        if (enabled_ && drawn_) std::fputs("\r\033[K", stderr);
    }

    /// Wipes the progress line, so that a message printed next starts on a clean line.
    void Clear() {
        if (enabled_ && drawn_) std::fputs("\r\033[K", stderr);
        stage_.clear();
        percent_ = -1;
    }

    void operator()(const std::string& stage, double fraction) {
        if (!enabled_) return;
        const int percent = static_cast<int>(fraction * 100.0 + 0.5);
        if (stage == stage_ && percent == percent_) return;
        stage_ = stage;
        percent_ = percent;
        std::fprintf(stderr, "\r\033[K%-14s %3d%%", stage.c_str(), percent);
        std::fflush(stderr);
        drawn_ = true;
    }

   private:
    bool enabled_;
    bool drawn_ = false;
    std::string stage_;
    int percent_ = -1;
};

/// The latest stage and percent, rewritten in a small file whenever the percent changes, for a
/// process that runs this one (`pipewall batch`) to show; no file when the path is empty.
class ProgressFile {
   public:
    explicit ProgressFile(std::string path) : path_(std::move(path)) {}

    void operator()(const std::string& stage, double fraction) {
        if (path_.empty()) return;
        const int percent = static_cast<int>(fraction * 100.0 + 0.5);
        if (stage == stage_ && percent == percent_) return;
        stage_ = stage;
        percent_ = percent;
        if (std::FILE* file = std::fopen(path_.c_str(), "w")) {
            std::fprintf(file, "%s %d%%\n", stage.c_str(), percent);
            std::fclose(file);
        }
    }

   private:
    std::string path_;
    std::string stage_;
    int percent_ = -1;
};

}  // namespace pipewall::cli
