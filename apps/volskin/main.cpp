// volskin: restores the volume that linear blend skinning loses, and bakes it into files.
#include <algorithm>
#include <cstdio>
#include <string>
#include <exception>
#include <fmt/core.h>

#include "commands.hpp"
#include "volskin/core/error.hpp"

int main(int argc, char** argv) {
  CLI::App app{"volskin: gives skinned, animated creatures back the volume that linear blend "
               "skinning loses at their joints, and bakes the corrected animation."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "volskin 0.1.0");
  int exit_code = volskin::exit_ok;
  volskin::app::add_info_command(app, exit_code);
  volskin::app::add_check_command(app, exit_code);
  volskin::app::add_segment_command(app, exit_code);
  volskin::app::add_bake_command(app, exit_code);
  volskin::app::add_batch_command(app, exit_code);
  volskin::app::add_preview_command(app, exit_code);
  volskin::app::add_synth_command(app, exit_code);
  volskin::app::add_subdivide_command(app, exit_code);
  volskin::app::require_finite_numbers(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) {  // --help, --version
      app.exit(e);
      return volskin::exit_ok;
    }
    // One line, like every other error (CLI11 would add a second "Run with --help" line).
    std::string what = e.what();
    std::replace(what.begin(), what.end(), '\n', ' ');
    fmt::print(stderr, "volskin: error: {} (see --help)\n", what);
    return volskin::exit_bad_input;
  } catch (const volskin::Error& e) {
    std::fflush(stdout);
    fmt::print(stderr, "volskin: error: {}\n", e.what());
    return e.exit_code();
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "volskin: error: out of memory\n");
    return volskin::exit_internal_error;
  } catch (const std::exception& e) {
    fmt::print(stderr, "volskin: internal error: {}\n", e.what());
    return volskin::exit_internal_error;
  }
  return exit_code;
}
