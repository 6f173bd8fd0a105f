#include "pipewall/io/atomic_file.h"

#include <gtest/gtest.h>

#include <csignal>
#include <filesystem>
#include <fstream>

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
