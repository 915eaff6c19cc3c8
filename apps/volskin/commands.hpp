#pragma once
// Subcommands of the volskin tool. Each add_*_command registers one CLI11 subcommand whose
// callback does the work and stores the process exit code in `exit_code`; bad input is thrown as
// volskin::Error and reported by main() as one line on stderr.
#include <CLI/CLI.hpp>

namespace volskin::app {

void add_info_command(CLI::App& app, int& exit_code);
void add_check_command(CLI::App& app, int& exit_code);
void add_segment_command(CLI::App& app, int& exit_code);
void add_bake_command(CLI::App& app, int& exit_code);
void add_batch_command(CLI::App& app, int& exit_code);
void add_preview_command(CLI::App& app, int& exit_code);
void add_synth_command(CLI::App& app, int& exit_code);
void add_subdivide_command(CLI::App& app, int& exit_code);

} // namespace volskin::app
