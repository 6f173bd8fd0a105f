#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <string>

namespace pipewall::test {

/// The running test's own scratch directory under the system temp folder, named by `prefix`, the
/// process id and the test's name: suites run concurrently from two checkouts, or by two CI jobs
/// on one machine, must not share (and delete) each other's files.
inline std::filesystem::path ScratchDir(const std::string& prefix) {
    std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    // Parameterised test names contain '/', which must not nest directories.
    std::replace(name.begin(), name.end(), '/', '_');
    return std::filesystem::temp_directory_path() /
           (prefix + "_" + std::to_string(::getpid()) + "_" + name);
}

}  // namespace pipewall::test
