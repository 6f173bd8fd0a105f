#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <string>

namespace pipewall::testing {

/// A fresh directory under the system temp dir, removed with everything in it at scope exit.
class TempDir {
   public:
    TempDir() {
        static std::atomic<unsigned> counter{0};
        const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
        std::string name = std::string("pipewall_io_") + (test ? test->name() : "test") +
                                 "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++);
        // Parameterised test names contain '/', which must not nest directories.
        std::replace(name.begin(), name.end(), '/', '_');
        path_ = std::filesystem::temp_directory_path() / name;
        std::filesystem::remove_all(path_);
        std::filesystem::create_directories(path_);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    ~TempDir() {
        std::error_code ignored;
        std::filesystem::remove_all(path_, ignored);
    }

    /// Path of `name` inside the directory.
    std::string File(const std::string& name) const { return (path_ / name).string(); }
    const std::filesystem::path& path() const { return path_; }

   private:
    std::filesystem::path path_;
};

/// Writes `bytes` verbatim to `path`.
inline void WriteBytes(const std::string& path, const std::string& bytes) {
    std::ofstream out(path, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    ASSERT_TRUE(out.good()) << path;
}

/// Appends the bytes of `value`, little-endian, or big-endian when `big_endian`.
template <typename T>
void AppendBinary(std::string& bytes, T value, bool big_endian = false) {
    char raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    if (big_endian) std::reverse(raw, raw + sizeof(T));
    bytes.append(raw, sizeof(T));
}

/// Expects `action` to throw exactly an `E` (not merely a sibling pipewall error) whose
/// message starts with `path` and contains each of `fragments`.
template <typename E, typename Action>
void ExpectThrowWithMessage(Action&& action, const std::string& path,
                            std::initializer_list<std::string> fragments) {
    try {
        action();
        ADD_FAILURE() << "no exception; expected one naming " << path;
    } catch (const E& error) {
        const std::string what = error.what();
        EXPECT_EQ(what.rfind(path, 0), 0u) << "message does not start with the path: " << what;
        for (const std::string& fragment : fragments) {
            EXPECT_NE(what.find(fragment), std::string::npos)
                << "message lacks '" << fragment << "': " << what;
        }
    } catch (const std::exception& error) {
        ADD_FAILURE() << "wrong exception type, message: " << error.what();
    }
}

}  // namespace pipewall::testing
