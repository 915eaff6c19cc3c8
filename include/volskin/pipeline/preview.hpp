#pragma once
// The interactive preview page of a bake: a folder that opens from disk (file://, no server) in
// a browser and plays the baked glTF with three.js, plain LBS beside the corrected creature.
#include <filesystem>
#include <vector>

#include "volskin/pipeline/bake.hpp"

namespace volskin {

/// The folder of the npm package `three` (it holds build/three.module.js), looked up in order:
///  1. the environment variable VOLSKIN_THREE;
///  2. .deps/three/node_modules/three of the checkout the executable runs from (the parent of
///     its build folder), then of the checkout it was configured in (scripts/install-deps.sh
///     installs it there);
///  3. node_modules/three in the current directory;
///  4. the global npm folders /usr/local/lib/node_modules/three, /usr/lib/node_modules/three.
/// \throw OptionError (one line) when VOLSKIN_THREE is set but is no three.js package, or when
///        no candidate holds one.
std::filesystem::path find_three();

/// The page plays the baked glTF: adds glb to options.formats unless glb or gltf is there.
void require_gltf_output(BakeOptions& options);

/// Where the preview page's three.js comes from.
struct PreviewOptions {
  std::filesystem::path three;  ///< the npm package folder; empty: find_three()
};

/// Writes the preview of a finished bake (`summary` of bake() into `out_dir`, which holds its
/// report.json and .volskin.glb or .gltf) into out_dir:
///  - index.html: the page (open it from disk);
///  - preview/app.js: the viewer, a classic script: pages opened from file:// may not load ES
///    modules or fetch files, so everything else comes as classic scripts too;
///  - preview/three.js: the module sources of three.js (core, GLTFLoader, OrbitControls and what
///    they import) as strings, which app.js loads through blob: URLs; preview/three-LICENSE;
///  - preview/data.js: report.json, per part the γ, region and volume triangles of
///    BakeSummary::vertex_data (with shape control also each vertex's profile value and each
///    zone's bind-pose frame, ShapeZoneFrame, which the page's zone frames pose), per clip the baked frame times and volumes (sums over regions:
///    rest V0, LBS, corrected, world units) and per region the volume ratios;
///  - preview/model.js: the baked glTF, base64.
/// The page measures the volume of the drawn (morphed and skinned) mesh on every baked frame of
/// every clip and then publishes {"clips", "frames", "maxVolumeError", …} as JSON in
/// `<pre id="status">`. All writes are atomic; on failure nothing of the preview is left.
/// Returns the files written.
/// \throw InputError when out_dir holds no report.json or the summary lists no baked glTF;
///        OptionError when three.js is not found; OutputError when a file cannot be written.
std::vector<std::filesystem::path> write_preview(const BakeSummary& summary, const std::filesystem::path& out_dir,
                                                 const PreviewOptions& options = {});

} // namespace volskin
