#include "pipewall/io/atomic_file.h"

#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

#include "pipewall/error.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

// The temporaries being written, for a signal handler to remove: a fixed table, because a
// handler may neither allocate nor take a lock. A run has a dozen outputs at once, nested writers
// included; a temporary beyond the table is still removed on every path but a signal.
struct TemporarySlot {
    std::atomic<int> state{0};  // 0 free, 1 being filled, 2 holds a path
    char path[4096] = {};
};
std::array<TemporarySlot, 128> g_temporaries;

int RegisterTemporary(const std::string& path) {
    if (path.size() >= sizeof(TemporarySlot::path)) return -1;
    for (std::size_t i = 0; i < g_temporaries.size(); ++i) {
        int expected = 0;
        if (!g_temporaries[i].state.compare_exchange_strong(expected, 1)) continue;
        std::memcpy(g_temporaries[i].path, path.c_str(), path.size() + 1);
        g_temporaries[i].state.store(2);
        return static_cast<int>(i);
    }
    return -1;
}

void UnregisterTemporary(int slot) {
    if (slot >= 0) g_temporaries[static_cast<std::size_t>(slot)].state.store(0);
}

extern "C" void RemoveTemporariesAndDie(int signal_number) {
    for (auto& slot : g_temporaries) {
        if (slot.state.load() == 2) ::unlink(slot.path);
    }
    // Die of the same signal, so that the parent sees what happened.
    ::signal(signal_number, SIG_DFL);
    ::raise(signal_number);
}

constexpr std::array<int, 3> kTerminatingSignals = {SIGINT, SIGTERM, SIGHUP};

// Holds the terminating signals back while the outputs are swapped, so that an interrupt lands
// before or after the commit, never between two renames.
class SignalsDeferred {
   public:
    SignalsDeferred() {
        sigset_t set;
        sigemptyset(&set);
        for (int s : kTerminatingSignals) sigaddset(&set, s);
        pthread_sigmask(SIG_BLOCK, &set, &previous_);
    }
    ~SignalsDeferred() { pthread_sigmask(SIG_SETMASK, &previous_, nullptr); }
    SignalsDeferred(const SignalsDeferred&) = delete;
    SignalsDeferred& operator=(const SignalsDeferred&) = delete;

   private:
    sigset_t previous_;
};

// The temporary keeps the final extension so that writers choosing a format by extension
// (OpenImageIO, the PLY/PCD writers) still pick the right one.
std::string TemporaryPathFor(const std::string& path, const char* kind = ".tmp") {
    static std::atomic<unsigned> counter{0};
    const fs::path final_path(path);
    const std::string stem = final_path.stem().string();
    const std::string tag = kind + std::to_string(::getpid()) + "_" + std::to_string(counter++);
    return (final_path.parent_path() / ("." + stem + tag + final_path.extension().string()))
        .string();
}

void RemoveQuietly(const std::string& path) {
    std::error_code ignored;
    fs::remove(path, ignored);
}

std::string Directory(const std::string& path) {
    const fs::path parent = fs::path(path).parent_path();
    return parent.empty() ? "." : parent.string();
}

// A rename is durable only once its directory is on disk, and a file's data only once it is.
void Sync(const std::string& path, const std::string& named, int flags) {
    const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
    if (fd < 0 || ::fsync(fd) != 0) {
        const std::string error = std::strerror(errno);
        if (fd >= 0) ::close(fd);
        throw IoError(named + ": cannot flush to disk: " + error);
    }
    ::close(fd);
}

std::string WriteToTemporary(const std::string& path,
                             const std::function<void(const std::string&)>& write) {
    const std::string temporary = TemporaryPathFor(path);
    const int slot = RegisterTemporary(temporary);
    try {
        write(temporary);
        if (!fs::exists(temporary)) throw IoError(path + ": writer produced no file");
        Sync(temporary, path, O_RDONLY);
    } catch (...) {
        RemoveQuietly(temporary);
        UnregisterTemporary(slot);
        throw;
    }
    UnregisterTemporary(slot);
    return temporary;
}

void Rename(const std::string& from, const std::string& to, const std::string& named) {
    std::error_code error;
    fs::rename(from, to, error);
    if (error) throw IoError(named + ": cannot move the finished file into place: " + error.message());
}

void WriteString(const std::string& path, const std::string& content) {
    std::ofstream out(path, std::ios::binary);
    out << content;
    out.close();
    if (!out) throw IoError(path + ": cannot write file");
}

}  // namespace

void CreateOutputDirectory(const std::string& dir) {
    std::error_code error;
    fs::create_directories(dir, error);
    if (error) throw IoError(dir + ": cannot create output directory: " + error.message());
}

void WriteFileAtomically(const std::string& path,
                         const std::function<void(const std::string&)>& write) {
    OutputTransaction transaction;
    transaction.Stage(path, write);
    transaction.Commit();
}

void WriteTextFileAtomically(const std::string& path, const std::string& content) {
    WriteFileAtomically(path, [&](const std::string& tmp) { WriteString(tmp, content); });
}

void RemoveTemporariesOnSignals() {
    struct sigaction action {};
    action.sa_handler = RemoveTemporariesAndDie;
    sigemptyset(&action.sa_mask);
    for (int s : kTerminatingSignals) sigaddset(&action.sa_mask, s);
    for (int s : kTerminatingSignals) sigaction(s, &action, nullptr);
}

OutputTransaction::~OutputTransaction() {
    for (const auto& s : staged_) {
        RemoveQuietly(s.temporary_path);
        UnregisterTemporary(s.slot);
    }
}

void OutputTransaction::Stage(const std::string& path,
                              const std::function<void(const std::string&)>& write) {
    // The write runs outside the lock, so that outputs staged from several threads are written
    // side by side; only the record of the finished temporary is shared.
    const std::string temporary = WriteToTemporary(path, write);
    const std::lock_guard<std::mutex> lock(staged_mutex_);
    // Registered again until the commit: an interrupt before it must not leave the file behind.
    staged_.push_back({temporary, path, RegisterTemporary(temporary)});
}

void OutputTransaction::StageText(const std::string& path, const std::string& content) {
    Stage(path, [&](const std::string& tmp) { WriteString(tmp, content); });
}

void OutputTransaction::RemoveStale(const std::string& path) { stale_.push_back(path); }

void OutputTransaction::Commit() {
    // Everything that will be replaced or removed, checked before anything changes: a directory
    // in the way would otherwise fail one rename after others had already happened.
    std::vector<std::string> displaced;
    std::set<std::string> seen;
    const auto displace = [&](const std::string& path) {
        std::error_code error;
        const fs::file_status status = fs::symlink_status(path, error);
        if (!fs::exists(status) || !seen.insert(path).second) return;
        if (!fs::is_regular_file(status) && !fs::is_symlink(status)) {
            throw IoError(path + ": cannot replace it with an output, it is not a file, got a " +
                          (fs::is_directory(status) ? "directory" : "special file"));
        }
        displaced.push_back(path);
    };
    for (const auto& s : staged_) displace(s.final_path);
    for (const auto& path : stale_) displace(path);

    const SignalsDeferred deferred;
    // Old files step aside first, so that a failure can put every one back: the folder then holds
    // the old outputs or the new ones, never a mix.
    std::vector<std::pair<std::string, std::string>> backups;  // (final, backup)
    std::vector<std::string> placed;
    const auto roll_back = [&] {
        for (const auto& path : placed) RemoveQuietly(path);
        for (const auto& [path, backup] : backups) {
            std::error_code ignored;
            fs::rename(backup, path, ignored);
        }
    };
    try {
        for (const auto& path : displaced) {
            const std::string backup = TemporaryPathFor(path, ".old");
            Rename(path, backup, path);
            backups.emplace_back(path, backup);
        }
        for (const auto& s : staged_) {
            Rename(s.temporary_path, s.final_path, s.final_path);
            placed.push_back(s.final_path);
        }
        std::set<std::string> directories;
        for (const auto& s : staged_) directories.insert(Directory(s.final_path));
        for (const auto& path : stale_) directories.insert(Directory(path));
        for (const auto& directory : directories) Sync(directory, directory, O_RDONLY | O_DIRECTORY);
    } catch (...) {
        roll_back();
        throw;
    }
    for (const auto& [path, backup] : backups) RemoveQuietly(backup);
    for (const auto& s : staged_) UnregisterTemporary(s.slot);
    staged_.clear();
    stale_.clear();
}

}  // namespace pipewall
