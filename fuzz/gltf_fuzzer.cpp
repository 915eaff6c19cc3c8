// libFuzzer target: bytes → load_gltf → Asset, then the work every command does with a loaded
// asset (weld every skinned part, pose the default pose and each clip's first and last frame).
//
// Input: one glTF file (binary when it starts with "glTF", else JSON), optionally followed by
// external files, each introduced by a line "\n#volskin-fuzz-file NAME\n"; they are written
// beside the glTF file under their (sanitised) names, so `"uri": "NAME"` finds them.
// See fuzz/README.md.
#include <cstdint>
#include <string>
#include <string_view>

#include "scratch.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/core/error.hpp"
#include "volskin/io/gltf.hpp"

namespace {

constexpr std::string_view file_marker = "\n#volskin-fuzz-file ";

void exercise(const volskin::Asset& asset) {
  const volskin::Character character = volskin::build_character(asset);
  volskin::FrameEvaluator evaluator(asset, character);
  evaluator.evaluate(nullptr, 0.0);
  for (std::size_t c = 0; c < asset.clips.size() && c < 4; ++c) {
    evaluator.evaluate(&asset.clips[c], asset.clips[c].start);
    evaluator.evaluate(&asset.clips[c], asset.clips[c].end);
    for (std::size_t p = 0; p < character.parts.size(); ++p) (void)evaluator.render(p);
  }
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input = volskin::fuzz::as_text(data, size);
  const auto folder = volskin::fuzz::fresh_scratch();
  std::size_t end = input.find(file_marker);
  const std::string_view gltf = input.substr(0, end);
  while (end != std::string_view::npos) {
    const std::size_t name_start = end + file_marker.size();
    const std::size_t name_end = input.find('\n', name_start);
    if (name_end == std::string_view::npos) break;
    end = input.find(file_marker, name_end + 1);
    const std::size_t content_end = end == std::string_view::npos ? input.size() : end;
    volskin::fuzz::write_scratch(folder, input.substr(name_start, name_end - name_start),
                                 input.substr(name_end + 1, content_end - name_end - 1));
  }
  const bool binary = gltf.substr(0, 4) == "glTF";
  const auto file = volskin::fuzz::write_scratch(folder, binary ? "input.glb" : "input.gltf", gltf);
  try {
    exercise(volskin::load_gltf(file));
  } catch (const volskin::Error&) {
    // bad input, reported with a message: the expected outcome
  }
  return 0;
}
