#pragma once

#include <CLI/CLI.hpp>
#include <deque>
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

   private:
    struct Flag {
        SettingInfo setting;
        std::vector<std::string> values;
        bool on = false;
        CLI::Option* option = nullptr;
    };
    std::deque<Flag> flags_;  // CLI11 holds references into each Flag
};

}  // namespace pipewall::cli
