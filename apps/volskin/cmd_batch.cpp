#include "commands.hpp"

namespace volskin::app {

void add_batch_command(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand("batch", "(in progress)");
  cmd->callback([&exit_code] { exit_code = 4; });
}

} // namespace volskin::app
