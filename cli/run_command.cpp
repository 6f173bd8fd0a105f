// Placeholder until the run subcommand lands; replaced by its owner.
#include "commands.h"
#include "pipewall/error.h"

namespace pipewall::cli {
Action AddRunCommand(CLI::App& app) {
    app.add_subcommand("run", "not built yet");
    return [] () -> int { throw Error("run: not built yet"); };
}
}  // namespace pipewall::cli
