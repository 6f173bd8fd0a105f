// Placeholder until the synth subcommand lands; replaced by its owner.
#include "commands.h"
#include "pipewall/error.h"

namespace pipewall::cli {
Action AddSynthCommand(CLI::App& app) {
    app.add_subcommand("synth", "not built yet");
    return [] () -> int { throw Error("synth: not built yet"); };
}
}  // namespace pipewall::cli
