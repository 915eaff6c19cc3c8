#include "commands.hpp"

namespace volskin::app {

void add_info_command(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand("info", "(in progress)");
  cmd->callback([&exit_code] { exit_code = 4; });
}

} // namespace volskin::app
