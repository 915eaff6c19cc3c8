// Corrects one frame of a glTF character through the installed package and prints its volumes:
//   correct_frame FILE [CLIP_INDEX TIME]
// Output: "V0 <bind volume> lbs <volume> corrected <volume> relative_error <|V/V0 - 1|>" per region.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <volskin/volskin.hpp>

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  try {
    const volskin::Asset asset = volskin::load_gltf(argv[1]);
    volskin::FrameCorrector corrector(asset);
    const std::size_t clip = argc > 2 ? std::strtoul(argv[2], nullptr, 10) : 0;
    const double t = argc > 3 ? std::strtod(argv[3], nullptr) : 0.5;
    corrector.correct(clip < asset.clips.size() ? &asset.clips[clip] : nullptr, t);
    double worst = 0;
    for (std::size_t p = 0; p < corrector.character().parts.size(); ++p) {
      const volskin::PartFrame frame = corrector.frame(p);
      for (std::size_t r = 0; r < frame.targets.size(); ++r) {
        const double v0 = corrector.targets()[p][r], after = frame.result->volume_after[r];
        worst = std::max(worst, std::abs(after / v0 - 1));
        std::printf("V0 %.17g lbs %.17g corrected %.17g relative_error %.3g\n", v0, frame.result->volume_before[r],
                    after, std::abs(after / v0 - 1));
      }
    }
    return worst <= 1e-12 ? 0 : 1;
  } catch (const volskin::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
