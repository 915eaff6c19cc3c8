#pragma once
// The options shared by `volskin bake` and `volskin batch`.
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "volskin/bake.hpp"

namespace volskin::app {

/// Raw option text before validation; resolve() turns it into BakeOptions.
struct BakeFlags {
  std::string method = "axes";
  std::string formats = "glb";
  std::string rest = "bind";
  std::string open = "skip";
  std::string segment;
  std::vector<std::string> clips;
  double fps = 30.0;
  GammaOptions gamma;
  double tolerance = 1e-4;
  int max_targets = 64;
  std::string regions_file, region_settings;
  bool no_validate = false;
  bool embed = false;    ///< a .gltf output embeds its external images
  int threads = 0;
  bool quiet = false;
  bool preview = false;  ///< bake only: also write the preview page

  void add_to(CLI::App& cmd);
  void add_preview_flag(CLI::App& cmd);  ///< --preview (bake, not batch)
  BakeOptions resolve() const;  ///< \throw OptionError
};

/// True when stderr is a terminal (progress is shown only there).
bool stderr_is_terminal();

} // namespace volskin::app
