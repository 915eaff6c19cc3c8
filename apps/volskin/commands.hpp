#pragma once
// Subcommands of the volskin tool. Each add_*_command registers one CLI11 subcommand whose
// callback does the work and stores the process exit code in `exit_code`; bad input is thrown as
// volskin::Error and reported by main() as one line on stderr.
#include <CLI/CLI.hpp>
#include <memory>
#include <string>

namespace volskin::app {

/// The files a command reads and writes, filled by the arguments add_command registers.
struct CommandFiles {
  std::string input;       ///< the positional argument "asset"
  std::string asset_root;  ///< --asset-root
  std::string output;      ///< -o,--output
};

/// The arguments add_command registers before a command's own options, in this order: the
/// positional "asset", --asset-root, -o,--output.
struct CommandArguments {
  /// The positional "asset" (required): a glTF file, one that must exist, or none.
  enum class Input { gltf, existing_gltf, none } input = Input::gltf;
  std::string asset_root{};   ///< the default --asset-root's help names; empty: no --asset-root
  std::string output_help{};  ///< -o,--output (required); empty: no such option
};

/// Adds subcommand `name` to `app` with its `arguments`, which write into `files`.
CLI::App* add_subcommand(CLI::App& app, const std::string& name, const std::string& description,
                         const CommandArguments& arguments, CommandFiles& files);

/// Registers a command: subcommand `name` and its `arguments`, then the command's own options
/// (`add_options`), all writing into one `Command` (a CommandFiles) that the callback, `run`,
/// reads after the parse; `run` stores the exit code.
template <class Command>
void add_command(CLI::App& app, int& exit_code, const std::string& name, const std::string& description,
                 const CommandArguments& arguments, void (*add_options)(CLI::App&, Command&),
                 void (*run)(const Command&, int&)) {
  auto command = std::make_shared<Command>();
  CLI::App* cmd = add_subcommand(app, name, description, arguments, *command);
  add_options(*cmd, *command);
  cmd->callback([command, run, &exit_code] { run(*command, exit_code); });
}

void add_info_command(CLI::App& app, int& exit_code);
void add_check_command(CLI::App& app, int& exit_code);
void add_segment_command(CLI::App& app, int& exit_code);
void add_bake_command(CLI::App& app, int& exit_code);
void add_batch_command(CLI::App& app, int& exit_code);
void add_preview_command(CLI::App& app, int& exit_code);
void add_synth_command(CLI::App& app, int& exit_code);
void add_subdivide_command(CLI::App& app, int& exit_code);

/// Every floating-point option of `app` and its subcommands (CLI11 type FLOAT) refuses a value
/// that is not a finite number (nan, inf): range checks alone let NaN through. Call after the
/// commands are added.
void require_finite_numbers(CLI::App& app);

} // namespace volskin::app
