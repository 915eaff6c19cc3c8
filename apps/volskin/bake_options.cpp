#include "bake_options.hpp"

#include <cstdio>
#include <fmt/core.h>
#include <sstream>
#include <unistd.h>

#include "volskin/core/error.hpp"

namespace volskin::app {

namespace {

/// An option whose value is one of `choices`, its default shown in the help.
CLI::Option* add_choice(CLI::App& cmd, const std::string& name, std::string& value,
                        const std::vector<std::string>& choices, const std::string& help) {
  return cmd.add_option(name, value, help)->check(CLI::IsMember(choices))->capture_default_str();
}

} // namespace

void BakeFlags::add_to(CLI::App& cmd) {
  add_correction_options(cmd);
  add_region_options(cmd);
  add_output_options(cmd);
}

void BakeFlags::add_correction_options(CLI::App& cmd) {
  method_option = add_choice(cmd, "--method", method, {"gradient", "axes", "normal", "none"},
                             "Correction: gradient (along the gamma-weighted volume gradient, the optimal step), "
                             "axes (exact x/y/z steps, 'rubber'), normal (along vertex normals, 'organic') or "
                             "none (plain LBS). Given explicitly, it applies to every region");
  shape_option = add_choice(cmd, "--shape", shape, {"none", "isotropic", "rubber", "muscle", "folds"},
                            "Shape control (docs/shape.md): share each region's change along its articulation's "
                            "bone, bend axis and third axis with a profile along the zone: isotropic (1/3 each, "
                            "hat on the joint), rubber (bend axis, narrow hat on the joint), muscle (0.1/0.1/0.8, "
                            "peak on the parent bone's middle), folds (0/0.5/0.5, peaks either side of the "
                            "joint), or none (the method's own directions). Given, it applies to every region");
  add_choice(cmd, "--axes-split", axes_split, {"gram", "equal"},
             "axes: share each region's change by the axes' Gram values (gram) or the seed's literal thirds (equal, "
             "for comparison)");
  add_choice(cmd, "--skinning", skinning, {"lbs", "dqs"},
             "Skinning the correction starts from: lbs or dqs (dual quaternions)");
  cmd.add_option("--fps", fps, "Frames per second at which clips are sampled")->check(CLI::Range(0.001, 10000.0))
      ->capture_default_str();
  cmd.add_option("--clip", clips, "Bake only this clip (repeatable; default: all clips)");
  cmd.add_option("--format", formats, "Comma-separated outputs: glb, gltf, pc2")->capture_default_str();
  add_choice(cmd, "--rest", rest, {"bind", "default-pose", "first-frame"},
             "Target volume: bind (bind shape), default-pose, first-frame (of each clip)");
  add_choice(cmd, "--open", open, {"auto", "cap", "skip"},
             "Components that are not closed, consistently oriented surfaces: auto (cap small holes for the volume, "
             "skip large openings), cap (always), skip (plain LBS)");
  cmd.add_option("--max-cap", max_cap, "--open auto: largest cap area, as a fraction of the component's surface")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  cmd.add_option("--max-step", max_step, "No vertex moves more than this fraction of its region's size (bounding-box "
                                          "diagonal); a frame that needs more is scaled back and reported (0: no bound)")
      ->check(CLI::Range(0.0, 100.0))->capture_default_str();
  strength_option = cmd.add_option("--strength", strength, "Fraction of the LBS volume change restored: 1 exact, "
                                                           "0.5 half, 0 plain LBS, above 1 overshoots")
                        ->check(CLI::Range(0.0, 1000.0))->capture_default_str();
  exponent_option = cmd.add_option("--gamma-exponent", gamma_exponent, "gamma <- gamma^e (gamma = 1 - max skin weight)")
                        ->check(CLI::PositiveNumber)->capture_default_str();
  floor_option = cmd.add_option("--gamma-floor", gamma_floor, "gamma <- max(gamma, floor): lets rigid parts move a little")
                     ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  smooth_option = cmd.add_option("--gamma-smooth", gamma_smooth, "Laplacian smoothing steps of the gamma map")
                      ->check(CLI::Range(0, 1000))->capture_default_str();
}

void BakeFlags::add_region_options(CLI::App& cmd) {
  contact_option = add_choice(cmd, "--contact", contact, {"avoid", "off"},
                              "avoid: lower gamma where the posed skin touches a part of itself it was far from at "
                              "rest, and re-solve where the correction would make faces intersect; off: never");
  distance_option = cmd.add_option("--contact-distance", contact_distance, "Contact falloff distance, in local mean edge "
                                                                           "lengths: gamma is lowered within it")
                        ->check(CLI::Range(0.1, 100.0))->capture_default_str();
  add_choice(cmd, "--contact-scope", contact_scope, {"clip", "frame"},
             "Decide how far contact lowers gamma once per clip (clip: the same for all its frames, smoother "
             "corrections, fewer morph targets) or per frame (frame: less gamma lowered far from contact)");
  cmd.add_option("--zone-ramp", zone_ramp,
                 "Articulation zones with contact scope clip: seconds over which the share of its own change a zone "
                 "keeps may go from none to all, so that where contact keeps a zone short of its target on some "
                 "frames the correction does not jump between frames (0: every frame on its own)")
      ->check(CLI::Range(0.0, 3600.0))->capture_default_str();
  add_choice(cmd, "--contact-parts", contact_parts, {"on", "off"},
             "on: intersecting face pairs between a corrected component and the other components of the same mesh "
             "(horns, eyes, teeth, open parts included) count like self-intersections in both contact stages, so the "
             "correction does not push the body through a part LBS kept clear of it; off: contact within each "
             "component only");
  cmd.add_flag("--no-intersections", no_intersections, "With --contact off: do not count self-intersecting face "
                                                       "pairs per frame (faster; the report then has none)");
  cmd.add_option("--regions", regions_file,
                 "Which volumes are kept: global (one per component: the whole creature), joints (articulation "
                 "zones: one per joint, borders across the bones where the skin is most rigid, so a bent "
                 "joint's volume comes back around that joint), or FILE.om (a RegionMesh saved by 'volskin segment')")
      ->default_str("global")
      ->check([](const std::string& text) -> std::string {
        if (text == "joints" || text == "global") return {};
        return CLI::ExistingFile(text);
      });
  cmd.add_option("--segment", segment, "Segment on the fly and keep each region's volume: sdf or bones "
                                       "(body parts, cut at the joints) or joints (= --regions joints)")
      ->check(CLI::IsMember({"sdf", "bones", "joints"}));
  cmd.add_option("--region-settings", region_settings,
                 "JSON file: {\"regions\": {\"<name>\": {\"method\": .., \"strength\": .., \"exponent\": .., "
                 "\"floor\": .., \"smoothing_steps\": .., \"contact\": .., \"contact_distance\": .., \"shape\": ..}, \"*\": {..}}}")
      ->check(CLI::ExistingFile);
}

void BakeFlags::add_output_options(CLI::App& cmd) {
  cmd.add_option("--tolerance", tolerance, "glTF morph targets: max vertex error relative to the bounding-box diagonal")
      ->check(CLI::PositiveNumber)->capture_default_str();
  cmd.add_option("--max-targets", max_targets, "glTF morph targets: at most this many per mesh")
      ->check(CLI::Range(1, 256))->capture_default_str();
  cmd.add_flag("--embed", embed, "A .gltf output embeds the input's external images as data URIs (default: copies "
                                 "them beside it; a .glb always embeds them)");
  cmd.add_flag("--no-validate", no_validate, "Skip the mesh validation before the bake");
  add_choice(cmd, "--seams", seams, {"weld", "keep"},
             "Render copies of one welded vertex (UV or normal seams) that carry different skin weights: weld gives "
             "them one set (their mean, top 4, renormalised) in the PC2 caches and the glTF's JOINTS/WEIGHTS, so the "
             "drawn surface stays closed (the report counts the changed vertices and the largest weight change); keep "
             "leaves the file's weights, whose seams open under skinning. The input file is never changed");
  add_asset_root_option(cmd, asset_root, cmd.get_name() == "batch" ? "LIBRARY" : "the asset's folder");
  cmd.add_option("-j,--threads", threads, "Worker threads (default: all cores)")->check(CLI::Range(0, 1024));
  cmd.add_option("--memory", memory,
                 fmt::format("Memory the bake may use, e.g. 512M, 4G (default: half of this machine's memory, {:.1f} GiB). "
                             "Above it the glTF corrections are kept in a temporary file beside the output (the output is "
                             "the same byte for byte); a bake that cannot fit even so stops before its first frame (exit 2). "
                             "batch: the whole batch's budget: files run in parallel only as far as their estimates fit",
                             default_memory_budget() / (1u << 30)));
  cmd.add_flag("-q,--quiet", quiet, "No progress and no summary on the terminal");
}

void add_asset_root_option(CLI::App& cmd, std::string& asset_root, const std::string& default_root) {
  cmd.add_option("--asset-root", asset_root,
                 "Every external file an asset names (glTF buffers and images: relative, absolute or file: URIs, "
                 "after resolving .., symbolic links and percent-encoding) must lie below DIR, else the asset is "
                 "refused (exit 2); other URI schemes are never fetched. Default: " + default_root)
      ->check(CLI::ExistingDirectory);
}

void BakeFlags::add_preview_flag(CLI::App& cmd) {
  cmd.add_flag("--preview", preview, "Also write DIR/index.html, a page that plays the bake in a browser "
                                     "(adds glb to --format when neither glb nor gltf is asked for)");
}

BakeOptions BakeFlags::resolve() const {
  BakeOptions o;
  const auto given = [](const CLI::Option* option) { return option && option->count() > 0; };
  ModelOptions& m = o.model;
  m.defaults = {.method = parse_method(method), .strength = strength, .exponent = gamma_exponent,
                .floor = gamma_floor, .smoothing_steps = gamma_smooth, .contact = parse_contact_mode(contact),
                .contact_distance = contact_distance};
  if (given(method_option)) m.overrides.method = m.defaults.method;
  if (given(strength_option)) m.overrides.strength = strength;
  if (given(exponent_option)) m.overrides.exponent = gamma_exponent;
  if (given(floor_option)) m.overrides.floor = gamma_floor;
  if (given(smooth_option)) m.overrides.smoothing_steps = gamma_smooth;
  if (given(contact_option)) m.overrides.contact = m.defaults.contact;
  if (given(distance_option)) m.overrides.contact_distance = contact_distance;
  m.defaults.shape = parse_shape(shape);
  if (given(shape_option)) m.overrides.shape = m.defaults.shape;
  m.measure_contact = !no_intersections;
  m.contact_across_components = contact_parts == "on";
  m.contact_scope = parse_contact_scope(contact_scope);
  m.zone_ramp = zone_ramp;
  m.corrector.axes_split = parse_axes_split(axes_split);
  m.corrector.max_step = max_step;
  m.open = parse_open_policy(open);
  m.max_cap_fraction = max_cap;
  const bool named_regions = regions_file == "joints" || regions_file == "global";
  if (!segment.empty() && !regions_file.empty()) throw OptionError("--segment and --regions exclude each other");
  if (regions_file == "joints") m.segment = SegmentMethod::joints;
  if (!segment.empty())
    m.segment = segment == "bones" ? SegmentMethod::bones : segment == "sdf" ? SegmentMethod::sdf : SegmentMethod::joints;
  if (!named_regions && !regions_file.empty()) {
    m.segment.reset();
    m.regions_file = regions_file;
  }
  m.region_settings = region_settings;
  o.skinning = parse_skinning(skinning);
  o.fps = fps;
  o.clips = clips;
  o.formats.clear();
  std::stringstream list(formats);
  for (std::string item; std::getline(list, item, ',');) {
    if (item.empty()) continue;
    const auto f = parse_format(item);
    if (std::find(o.formats.begin(), o.formats.end(), f) == o.formats.end()) o.formats.push_back(f);
  }
  if (o.formats.empty()) throw OptionError("--format: no output format given (glb, gltf, pc2)");
  o.rest = parse_rest(rest);
  o.morph.tolerance = tolerance;
  o.gltf.embed_images = embed;
  o.morph.max_targets = max_targets;
  o.validate = !no_validate;
  o.seams = parse_seam_policy(seams);
  if (!memory.empty()) o.memory = parse_memory_size(memory);
  o.asset_root = asset_root;
  return o;
}

bool stderr_is_terminal() { return ::isatty(STDERR_FILENO) == 1; }

} // namespace volskin::app
