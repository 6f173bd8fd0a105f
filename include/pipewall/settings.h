#pragma once

#include <string>
#include <vector>

namespace pipewall {

/// One setting of a command, as the command line offers it: `--<key with '-' for '_'>`, the
/// same key as in the command's JSON settings and `--set key=value`.
struct SettingInfo {
    /// How the command line takes the value: one word or number, a switch (given = true), a
    /// comma-separated list of `arity` numbers (of any length when `arity` is 0), or a list of
    /// words, one per value and the flag repeated for more (`--filter a --filter b`).
    enum class Kind { kValue, kSwitch, kList, kTextList };

    std::string key;
    std::string help;
    /// The default, as JSON (`0.05`, `"mm"`, `[0.0,0.0,1.0]`; `null`: unset, as the help says).
    std::string default_json;
    Kind kind = Kind::kValue;
    int arity = 1;
};

/// A command line's `--set` assignments when the command takes two grammars, the pipeline's and
/// its own (`sweep`, `batch`): those of its own keys (`<prefix>key=value`, e.g. `sweep.voxels=[3,2]`,
/// the prefix taken off) and the others, the pipeline's; each in the given order.
struct SplitSettingAssignments {
    std::vector<std::string> own;
    std::vector<std::string> others;
};
inline SplitSettingAssignments SplitAssignments(const std::vector<std::string>& assignments,
                                                const std::string& prefix) {
    SplitSettingAssignments split;
    for (const std::string& assignment : assignments) {
        if (assignment.rfind(prefix, 0) == 0) {
            split.own.push_back(assignment.substr(prefix.size()));
        } else {
            split.others.push_back(assignment);
        }
    }
    return split;
}

}  // namespace pipewall
