// Placeholder until the compare subcommand lands; replaced by its owner.
#include "commands.h"
#include "pipewall/error.h"

namespace pipewall::cli {
Action AddCompareCommand(CLI::App& app) {
    app.add_subcommand("compare", "not built yet");
    return [] () -> int { throw Error("compare: not built yet"); };
}
}  // namespace pipewall::cli
