#include "pipewall/io/atomic_file.h"

#include <gtest/gtest.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include "io_test_support.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

std::string Contents(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::vector<std::string> Names(const fs::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename());
    std::sort(names.begin(), names.end());
    return names;
}

void Write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

TEST(CreateOutputDirectory, CreatesParentsAcceptsAnExistingFolderAndRefusesAFileNamingIt) {
    TempDir dir;
    const std::string nested = dir.File("a/b/out");
    CreateOutputDirectory(nested);
    EXPECT_TRUE(fs::is_directory(nested));
    CreateOutputDirectory(nested);

    Write(dir.File("file"), "not a folder");
    for (const std::string& blocked : {dir.File("file"), dir.File("file/out")}) {
        try {
            CreateOutputDirectory(blocked);
            ADD_FAILURE() << "created " << blocked;
        } catch (const IoError& e) {
            EXPECT_EQ(std::string(e.what()).rfind(blocked + ": cannot create output directory: ", 0),
                      0u)
                << e.what();
        }
    }
}

// Issue 13: a rename failing after others had happened left a mix of old and new files.
TEST(OutputTransaction, AnOutputPathThatIsADirectoryFailsTheCommitBeforeAnythingMoves) {
    TempDir dir;
    Write(dir.File("a.txt"), "old a");
    Write(dir.File("b.txt"), "old b");
    fs::create_directories(dir.File("c.txt"));
    {
        OutputTransaction outputs;
        outputs.StageText(dir.File("a.txt"), "new a");
        outputs.StageText(dir.File("b.txt"), "new b");
        outputs.StageText(dir.File("c.txt"), "new c");
        try {
            outputs.Commit();
            ADD_FAILURE() << "committed";
        } catch (const IoError& e) {
            EXPECT_EQ(std::string(e.what()),
                      dir.File("c.txt") +
                          ": cannot replace it with an output, it is not a file, got a directory");
        }
    }
    EXPECT_EQ(Contents(dir.File("a.txt")), "old a");
    EXPECT_EQ(Contents(dir.File("b.txt")), "old b");
    EXPECT_EQ(Names(dir.path()), (std::vector<std::string>{"a.txt", "b.txt", "c.txt"}));
}

TEST(OutputTransaction, CommitReplacesOutputsAndRemovesStaleOnesOnly) {
    TempDir dir;
    Write(dir.File("map.exr"), "old map");
    Write(dir.File("mesh.ply"), "old mesh");
    Write(dir.File("notes.txt"), "user's");
    {
        OutputTransaction outputs;
        outputs.StageText(dir.File("map.exr"), "new map");
        outputs.RemoveStale(dir.File("map.exr"));
        outputs.RemoveStale(dir.File("mesh.ply"));
        outputs.RemoveStale(dir.File("absent.ply"));
        // Nothing changes before the commit.
        EXPECT_EQ(Contents(dir.File("map.exr")), "old map");
        EXPECT_EQ(Contents(dir.File("mesh.ply")), "old mesh");
        outputs.Commit();
    }
    EXPECT_EQ(Contents(dir.File("map.exr")), "new map");
    EXPECT_EQ(Names(dir.path()), (std::vector<std::string>{"map.exr", "notes.txt"}));
}

TEST(OutputTransaction, AnUncommittedTransactionLeavesNoTrace) {
    TempDir dir;
    Write(dir.File("map.exr"), "old map");
    {
        OutputTransaction outputs;
        outputs.StageText(dir.File("map.exr"), "new map");
        outputs.RemoveStale(dir.File("map.exr"));
    }
    EXPECT_EQ(Contents(dir.File("map.exr")), "old map");
    EXPECT_EQ(Names(dir.path()), (std::vector<std::string>{"map.exr"}));
}

// `pipewall run` stages its outputs from several threads at once.
TEST(OutputTransaction, OutputsStagedFromSeveralThreadsAtOnceAllCommit) {
    TempDir dir;
    constexpr int kThreads = 8, kFilesEach = 16;
    {
        OutputTransaction outputs;
        std::vector<std::thread> threads;
        for (int t = 0; t < kThreads; ++t) {
            threads.emplace_back([&, t] {
                for (int f = 0; f < kFilesEach; ++f) {
                    const std::string name = std::to_string(t) + "_" + std::to_string(f) + ".txt";
                    outputs.StageText(dir.File(name), name);
                }
            });
        }
        for (std::thread& thread : threads) thread.join();
        outputs.Commit();
    }
    const std::vector<std::string> names = Names(dir.path());
    ASSERT_EQ(names.size(), std::size_t(kThreads * kFilesEach));
    for (const std::string& name : names) EXPECT_EQ(Contents(dir.File(name)), name);
}

// A write failing while others are half-written: once the transaction is gone (as when the
// run's first error unwinds it) no new output and no temporary is left, the earlier output is
// untouched, and the failure names its file.
TEST(OutputTransaction, AWriteFailingWhileOthersAreBeingWrittenLeavesNoOutputAndNoTemporary) {
    TempDir dir;
    Write(dir.File("map.exr"), "old map");
    const std::string failing = dir.File("figure.png");
    std::string error;
    {
        OutputTransaction outputs;
        constexpr int kWriters = 3;
        std::atomic<int> writing{0};
        // Each writer has its temporary half-written when it waits for the others.
        const auto write_half = [&](const std::string& temporary) {
            Write(temporary, "half written");
            ++writing;
            while (writing.load() < kWriters) std::this_thread::yield();
        };
        std::vector<std::thread> threads;
        for (const char* name : {"map.exr", "mesh.ply"}) {
            threads.emplace_back([&, name] {
                outputs.Stage(dir.File(name), [&](const std::string& temporary) {
                    write_half(temporary);
                    Write(temporary, std::string("new ") + name);
                });
            });
        }
        threads.emplace_back([&] {
            try {
                outputs.Stage(failing, [&](const std::string& temporary) {
                    write_half(temporary);
                    throw IoError(failing + ": PLplot failed: no space left on device");
                });
            } catch (const IoError& e) {
                error = e.what();
            }
        });
        for (std::thread& thread : threads) thread.join();
        // The two finished writes wait for a commit as temporaries beside the old map.
        EXPECT_EQ(Names(dir.path()).size(), 3u);
    }
    EXPECT_EQ(error, failing + ": PLplot failed: no space left on device");
    EXPECT_EQ(Names(dir.path()), (std::vector<std::string>{"map.exr"}));
    EXPECT_EQ(Contents(dir.File("map.exr")), "old map");
}

// Issue 13: an interrupted run left its temporaries behind.
TEST(OutputTransactionDeathTest, ATerminatingSignalRemovesTheTemporaries) {
    TempDir dir;
    const auto interrupted_run = [&] {
        RemoveTemporariesOnSignals();
        OutputTransaction outputs;
        outputs.StageText(dir.File("map.exr"), "staged, waiting for the commit");
        outputs.Stage(dir.File("mesh.ply"), [](const std::string& temporary) {
            Write(temporary, "being written");
            std::raise(SIGTERM);
        });
        outputs.Commit();
    };
    EXPECT_EXIT(interrupted_run(), ::testing::KilledBySignal(SIGTERM), "");
    EXPECT_TRUE(Names(dir.path()).empty()) << Names(dir.path()).front();
}

}  // namespace
}  // namespace pipewall
