#pragma once
// The options shared by `volskin bake` and `volskin batch`.
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "commands.hpp"
#include "volskin/pipeline/bake.hpp"

namespace volskin::app {

/// Raw option text before validation; resolve() turns it into BakeOptions.
struct BakeFlags {
  std::string method = "gradient";
  std::string shape = "none";
  std::string axes_split = "gram";
  std::string skinning = "lbs";
  std::string formats = "glb";
  std::string rest = "bind";
  std::string open = "auto";
  std::string segment;
  std::string contact = "avoid";
  std::vector<std::string> clips;
  double fps = 30.0;
  double strength = 1.0, gamma_exponent = 1.0, gamma_floor = 0.0;
  int gamma_smooth = 0;
  double max_cap = 0.05, max_step = 0.25;
  double contact_distance = 2.0;
  std::string contact_scope = "clip";
  double zone_ramp = 0.25;
  bool no_intersections = false;
  double tolerance = 1e-4;
  int max_targets = 64;
  std::string regions_file, region_settings;
  std::string asset_root;  ///< external files of the input must lie below it (default: its folder; batch: LIBRARY)
  bool no_validate = false;
  std::string seams = "weld";
  std::string contact_parts = "on";
  bool embed = false;    ///< a .gltf output embeds its external images
  int threads = 0;
  std::string memory;    ///< --memory: empty for the default budget
  bool quiet = false;
  bool preview = false;  ///< bake only: also write the preview page

  void add_to(CLI::App& cmd);
  void add_preview_flag(CLI::App& cmd);  ///< --preview (bake, not batch)
  BakeOptions resolve() const;  ///< \throw OptionError

private:
  void add_correction_options(CLI::App& cmd);  ///< --method … --gamma-smooth
  void add_region_options(CLI::App& cmd);      ///< --contact … --region-settings
  void add_output_options(CLI::App& cmd);      ///< --tolerance … --quiet

  /// The options whose explicit use overrides stored and file region settings.
  CLI::Option *shape_option = nullptr;
  CLI::Option *method_option = nullptr, *strength_option = nullptr, *exponent_option = nullptr,
              *floor_option = nullptr, *smooth_option = nullptr, *contact_option = nullptr, *distance_option = nullptr;
};

/// The arguments of bake and preview before their BakeFlags: the asset (an existing file) and
/// -o,--output DIR.
inline const CommandArguments bake_arguments{.input = CommandArguments::Input::existing_gltf,
                                             .output_help = "Output folder (created if needed)"};

/// Adds --asset-root DIR to a command that loads an asset (bake options do it themselves).
/// `default_root` names the default in the help text.
void add_asset_root_option(CLI::App& cmd, std::string& asset_root, const std::string& default_root);

/// True when stderr is a terminal (progress is shown only there).
bool stderr_is_terminal();

} // namespace volskin::app
