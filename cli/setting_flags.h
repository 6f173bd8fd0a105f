#pragma once

#include <CLI/CLI.hpp>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "pipewall/settings.h"

namespace pipewall::cli {

/// One command-line flag per setting of a command (`--pit-depth-min` for `pit_depth_min`), handed
/// back as `key=value` assignments to the library's loader: flags, `--set` and settings files then
/// share one grammar, one validation and one set of error messages.
class SettingFlags {
   public:
    SettingFlags(CLI::App& command, const std::vector<SettingInfo>& settings);

    /// The flags given, as key=value, in the order of the settings.
    std::vector<std::string> Assignments() const;

    /// The flag of `key`, for what CLI11 checks before the loader runs (an existing file, flags
    /// that need or exclude each other).
    CLI::Option* Option(const std::string& key) const;

   private:
    struct Flag {
        SettingInfo setting;
        std::vector<std::string> values;
        bool on = false;
        CLI::Option* option = nullptr;
    };
    std::deque<Flag> flags_;  // CLI11 holds references into each Flag
};

/// A command's whole settings grammar on its command line: `--config FILE` (a JSON object of its
/// settings), one flag per setting, then `--set key=value`, each applied over the one before.
class CommandSettings {
   public:
    /// `file_help` says what the settings file holds.
    CommandSettings(CLI::App& command, const std::vector<SettingInfo>& settings,
                    const std::string& file_help);
    CommandSettings(const CommandSettings&) = delete;  // CLI11 holds references into it
    CommandSettings& operator=(const CommandSettings&) = delete;

    /// The settings file given; empty when none.
    const std::string& file() const { return file_; }
    /// The flags given, then each --set, as key=value.
    std::vector<std::string> Assignments() const;
    CLI::Option* Option(const std::string& key) const { return flags_->Option(key); }

   private:
    std::string file_;
    std::vector<std::string> overrides_;
    std::unique_ptr<SettingFlags> flags_;  // made after --config and --set, which help lists first
};

}  // namespace pipewall::cli
