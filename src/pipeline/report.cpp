#include <algorithm>
#include <cmath>
#include <fmt/core.h>
#include <nlohmann/json.hpp>
#include <sstream>

#include "bake_detail.hpp"
#include "volskin/core/corrector/region_settings.hpp"
#include "volskin/io/atomic_file.hpp"

namespace volskin {

nlohmann::json bake_options_json(const BakeOptions& o) {
  const ModelOptions& m = o.model;
  nlohmann::json formats = nlohmann::json::array();
  for (const auto f : o.formats) formats.push_back(to_string(f));
  return {{"method", to_string(*m.defaults.method)},
          {"defaults", to_json(m.defaults)},
          {"overrides", to_json(m.overrides)},
          {"corrector", {{"tolerance", m.corrector.tolerance}, {"max_iterations", m.corrector.max_iterations},
                         {"axes_split", to_string(m.corrector.axes_split)}, {"max_step", m.corrector.max_step}}},
          {"skinning", to_string(o.skinning)},
          {"fps", o.fps},
          {"rest", to_string(o.rest)},
          {"open", to_string(m.open)},
          {"max_cap_fraction", m.max_cap_fraction},
          {"contact", {{"rounds", m.contact_rounds}, {"rings", m.contact_rings}, {"measure", m.measure_contact},
                       {"scope", to_string(m.contact_scope)}, {"clip_passes", m.contact_clip_passes}, {"zone_ramp", m.zone_ramp},
                       {"across_components", m.contact_across_components}}},
          {"clips", o.clips},
          {"segment", m.segment ? nlohmann::json(*m.segment == SegmentMethod::bones ? "bones" : *m.segment == SegmentMethod::sdf ? "sdf" : "joints") : nlohmann::json(nullptr)},
          {"regions", m.regions_file.empty() ? nlohmann::json(nullptr) : nlohmann::json(m.regions_file.string())},
          {"region_settings", m.region_settings.empty() ? nlohmann::json(nullptr) : nlohmann::json(m.region_settings.string())},
          {"morph", {{"tolerance", o.morph.tolerance}, {"max_targets", o.morph.max_targets}}},
          {"gltf", {{"embed_images", o.gltf.embed_images}}},
          {"validate", o.validate},
          {"seams", to_string(o.seams)},
          {"formats", formats}};
}

} // namespace volskin

namespace volskin::detail {

namespace {

/// Shortest round-trip text of a double, for deterministic reports.
std::string num(double v) { return fmt::format("{}", v); }

/// One clip of report.json's "clips".
nlohmann::json clip_json(const ClipSummary& c) {
  return nlohmann::json({{"name", c.name}, {"index", c.index}, {"frames", c.frames}, {"duration", c.duration},
                         {"lbs_volume_ratio_min", c.lbs_volume_ratio_min}, {"lbs_volume_ratio_max", c.lbs_volume_ratio_max},
                         {"corrected_volume_ratio_min", c.corrected_volume_ratio_min},
                         {"corrected_volume_ratio_max", c.corrected_volume_ratio_max},
                         {"max_volume_error", c.max_volume_error}, {"max_region_volume_error", c.max_region_volume_error},
                         {"worst_region", {{"lbs_change", c.max_region_lbs_change}, {"lbs_region", c.worst_lbs_region},
                                           {"corrected_change", c.max_region_corrected_change},
                                           {"corrected_region", c.worst_corrected_region}}},
                         {"worst_articulation", c.worst_lbs_articulation.empty()
                                                    ? nlohmann::json(nullptr)
                                                    : nlohmann::json{{"lbs_change", c.max_articulation_lbs_change},
                                                                     {"lbs_articulation", c.worst_lbs_articulation},
                                                                     {"corrected_change", c.max_articulation_corrected_change},
                                                                     {"corrected_articulation", c.worst_corrected_articulation}}},
                         {"max_displacement", c.max_displacement}, {"max_displacement_fraction", c.max_displacement_fraction},
                         {"max_frame_change",
                          {{"world", c.max_frame_change}, {"fraction", c.max_frame_change_fraction}, {"frame", c.max_frame_change_frame}}},
                         {"efficiency", {{"max", c.max_efficiency}, {"mean", c.mean_efficiency}}},
                         {"frames_not_converged", c.frames_not_converged}, {"frames_step_limited", c.frames_step_limited},
                         {"self_intersections",
                          c.contact_measured
                              ? nlohmann::json{{"base_max", c.base_pairs_max}, {"corrected_max", c.corrected_pairs_max},
                                               {"frames_base", c.frames_base_pairs}, {"frames_corrected", c.frames_corrected_pairs},
                                               {"frames_contact", c.frames_contact}, {"frames_added", c.frames_added},
                                               {"frames_whole_volume", c.frames_whole_volume},
                                               {"frames_ramped", c.frames_ramped},
                                               {"added_reason", c.frames_added.empty() ? nlohmann::json(nullptr)
                                                                                        : nlohmann::json(c.added_reason)}}
                              : nlohmann::json(nullptr)}});
}

nlohmann::json report_json(const BakeSummary& s, const BakeOptions& options,
                           const std::vector<std::filesystem::path>& written, const std::filesystem::path& out_dir) {
  nlohmann::json j;
  j["volskin"] = "0.1.0";
  j["input"] = s.input.string();
  nlohmann::json settings = bake_options_json(options);
  j["settings"] = settings;
  nlohmann::json clips = nlohmann::json::array();
  for (const auto& c : s.clips) clips.push_back(clip_json(c));
  j["clips"] = clips;
  nlohmann::json regions = nlohmann::json::array();
  for (const auto& r : s.regions) {
    nlohmann::json region = {{"part", r.part}, {"name", r.name}, {"faces", r.faces}, {"corrected", r.corrected},
                             {"settings", to_json(r.settings)}, {"rest_volume", r.rest_volume},
                             {"cuts", r.cuts}, {"cut_area_fraction", r.cut_area_fraction},
                             {"movable_share", r.movable_share}, {"max_displacement", r.max_displacement},
                             {"max_lbs_change", r.max_lbs_change}, {"max_corrected_change", r.max_corrected_change}};
    if (!r.note.empty()) region["note"] = r.note;
    regions.push_back(region);
  }
  j["regions"] = regions;
  nlohmann::json articulations = nlohmann::json::array();
  for (const auto& a : s.articulations)
    articulations.push_back({{"part", a.part}, {"name", a.name}, {"zone", a.zone}, {"rest_volume", a.rest_volume},
                             {"max_lbs_change", a.max_lbs_change}, {"max_corrected_change", a.max_corrected_change}});
  j["articulations"] = articulations;
  nlohmann::json components = nlohmann::json::array(), uncorrected = nlohmann::json::array();
  for (const auto& c : s.components) {
    nlohmann::json entry = {{"part", c.part}, {"component", c.component}, {"faces", c.faces}, {"corrected", c.corrected}};
    if (!c.reason.empty()) entry["reason"] = c.reason;
    components.push_back(entry);
    if (!c.corrected) uncorrected.push_back(entry);
  }
  j["components"] = components;
  j["uncorrected_components"] = uncorrected;
  if (!s.attached.empty()) {
    nlohmann::json attached = nlohmann::json::array();
    for (const auto& a : s.attached)
      attached.push_back({{"part", a.part}, {"component", a.component}, {"faces", a.faces}, {"skin_vertices", a.skin_vertices},
                          {"max_skin_displacement", a.max_skin_displacement},
                          {"displacement_fraction", a.displacement_fraction}});
    j["attached_parts"] = attached;
  }
  if (!s.seams.empty()) {
    nlohmann::json seams = nlohmann::json::array();
    for (const auto& m : s.seams)
      seams.push_back({{"mesh", m.mesh}, {"seam_vertices", m.seam_vertices}, {"render_vertices", m.render_vertices},
                       {"max_weight_change", m.max_weight_change}});
    j["seams_welded"] = seams;
  }
  if (s.morph) {
    nlohmann::json meshes = nlohmann::json::array();
    for (const auto& m : s.morph->meshes)
      meshes.push_back({{"node", m.node}, {"mesh", m.mesh}, {"targets", m.targets}, {"max_error", m.max_error},
                        {"met_tolerance", m.met_tolerance}});
    j["morph_targets"] = {{"tolerance", options.morph.tolerance}, {"max_targets", options.morph.max_targets},
                          {"meshes", meshes}, {"file_size", s.morph->file_size}};
  }
  nlohmann::json files = nlohmann::json::array();
  for (const auto& w : written) files.push_back(std::filesystem::relative(w, out_dir).generic_string());
  j["written"] = files;
  j["warnings"] = s.warnings;
  return j;
}

std::string frames_csv(const BakeSummary& s) {
  std::string out = "clip,frame,time,part,region,rest_volume,target_volume,lbs_volume,corrected_volume,"
                    "lbs_ratio,corrected_relative_error,max_displacement,displacement_fraction,efficiency,status,"
                    "base_pairs,corrected_pairs,added_pairs,contact_lowered,contact_rounds,shape_limited\n";
  for (const auto& f : s.frames) {
    const auto clip = std::find_if(s.clips.begin(), s.clips.end(), [&](const ClipSummary& c) { return c.index == f.clip; });
    std::size_t region = 0;
    for (std::size_t g = 0; g < s.regions.size(); ++g)
      if (s.regions[g].part == f.part) { region = g + static_cast<std::size_t>(f.region); break; }
    const double error = f.target_volume != 0 ? f.corrected_volume / f.target_volume - 1 : 0.0;
    const ContactResult& c = f.contact;
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", clip != s.clips.end() ? clip->name : "", f.frame,
                       num(f.time), f.part, region < s.regions.size() ? s.regions[region].name : "",
                       num(f.rest_volume), num(f.target_volume), num(f.lbs_volume), num(f.corrected_volume),
                       num(f.rest_volume != 0 ? f.lbs_volume / f.rest_volume : 0.0), num(error),
                       num(f.max_displacement), num(f.displacement_fraction),
                       std::isfinite(f.efficiency) ? num(f.efficiency) : "", to_string(f.status),
                       c.measured ? std::to_string(c.base_pairs) : "", c.measured ? std::to_string(c.corrected_pairs) : "",
                       c.measured ? std::to_string(c.added_pairs) : "", c.lowered, c.rounds, f.shape_limited ? 1 : 0);
  }
  return out;
}

std::string svg_escape(const std::string& text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
    case '<': out += "&lt;"; break;
    case '>': out += "&gt;"; break;
    case '&': out += "&amp;"; break;
    case '"': out += "&quot;"; break;
    default: out += c;
    }
  }
  return out;
}

/// "Nice" tick step for a range: 1, 2 or 5 times a power of ten.
double tick_step(double range, int ticks) {
  const double raw = range / std::max(ticks, 1);
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  for (const double m : {1.0, 2.0, 5.0, 10.0})
    if (m * power >= raw) return m * power;
  return 10 * power;
}

// The layout of volume.svg: one panel per clip, in pixels.
constexpr int svg_width = 860, svg_panel = 260, svg_left = 70, svg_right = 50, svg_top = 40, svg_bottom = 40;

/// A clip's curves over its frames: volume change (% of V0), LBS and corrected, and largest step (% of the diagonal).
struct ClipCurves {
  std::vector<double> t, lbs, corrected, displacement;
};

ClipCurves clip_curves(const BakeSummary& s, const ClipSummary& clip) {
  ClipCurves c;
  std::vector<double> v0s;
  for (const auto& f : s.frames) {
    if (f.clip != clip.index) continue;
    if (c.t.empty() || f.frame >= static_cast<int>(c.t.size())) {
      c.t.push_back(f.time);
      c.lbs.push_back(0);
      c.corrected.push_back(0);
      c.displacement.push_back(0);
      v0s.push_back(0);
    }
    c.displacement[f.frame] = std::max(c.displacement[f.frame], 100 * f.displacement_fraction);
    c.lbs[f.frame] += f.lbs_volume;
    c.corrected[f.frame] += f.corrected_volume;
    v0s[f.frame] += f.rest_volume;
  }
  for (std::size_t i = 0; i < c.t.size(); ++i) {
    c.lbs[i] = v0s[i] != 0 ? 100 * (c.lbs[i] / v0s[i] - 1) : 0;
    c.corrected[i] = v0s[i] != 0 ? 100 * (c.corrected[i] / v0s[i] - 1) : 0;
  }
  return c;
}

/// A panel's plot area and the ranges its axes show.
struct Panel {
  double x0 = 0, y0 = 0, plot_w = 0, plot_h = 0;
  double lo = 0, hi = 0, step = 0;  ///< volume change axis
  double t_lo = 0, t_hi = 0;        ///< time axis

  double px(double time) const { return x0 + (time - t_lo) / (t_hi - t_lo) * plot_w; }
  double py(double v) const { return y0 + (hi - v) / (hi - lo) * plot_h; }
};

Panel panel_of(std::size_t ci, const ClipCurves& c) {
  Panel p;
  p.y0 = svg_top + static_cast<double>(ci) * svg_panel + 20, p.plot_h = svg_panel - svg_top - svg_bottom;
  p.x0 = svg_left, p.plot_w = svg_width - svg_left - svg_right;
  double lo = 0, hi = 0;
  for (const double v : c.lbs) { lo = std::min(lo, v); hi = std::max(hi, v); }
  for (const double v : c.corrected) { lo = std::min(lo, v); hi = std::max(hi, v); }
  if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
  p.step = tick_step(hi - lo, 5);
  p.lo = std::floor(lo / p.step) * p.step;
  p.hi = std::ceil(hi / p.step) * p.step;
  p.t_lo = c.t.empty() ? 0 : c.t.front();
  p.t_hi = c.t.empty() || c.t.back() <= p.t_lo ? p.t_lo + 1 : c.t.back();
  return p;
}

/// The largest displacement of each frame, on its own axis at the right (% of the diagonal).
void displacement_curve(std::ostringstream& svg, const Panel& p, const ClipCurves& c) {
  double dmax = 0;
  for (const double v : c.displacement) dmax = std::max(dmax, v);
  if (!(dmax > 0)) return;
  const double dstep = tick_step(dmax, 4);
  dmax = std::ceil(dmax / dstep) * dstep;
  auto pyd = [&](double v) { return p.y0 + (1 - v / dmax) * p.plot_h; };
  for (double v = 0; v <= dmax + dstep / 2; v += dstep)
    svg << fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" fill=\"#2ca02c\">{:g}%</text>\n", p.x0 + p.plot_w + 4, pyd(v) + 4, v);
  svg << "<polyline fill=\"none\" stroke=\"#2ca02c\" stroke-width=\"1.5\" stroke-dasharray=\"2 2\" points=\"";
  for (std::size_t i = 0; i < c.displacement.size(); ++i) svg << fmt::format("{:.1f},{:.1f} ", p.px(c.t[i]), pyd(c.displacement[i]));
  svg << "\"/>\n";
}

void panel_legend(std::ostringstream& svg, const Panel& p, const ClipSummary& clip) {
  const double lx = p.x0 + p.plot_w - 230, ly = p.y0 + 14;
  svg << fmt::format("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"222\" height=\"56\" fill=\"white\" stroke=\"#ccc\"/>\n", lx - 6, ly - 12);
  svg << fmt::format("<line x1=\"{:.1f}\" x2=\"{:.1f}\" y1=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"#2ca02c\" stroke-width=\"1.5\" "
                     "stroke-dasharray=\"2 2\"/><text x=\"{:.1f}\" y=\"{:.1f}\">largest step (% of diagonal)</text>\n",
                     lx, lx + 24, ly + 30, ly + 30, lx + 30, ly + 34);
  svg << fmt::format("<line x1=\"{:.1f}\" x2=\"{:.1f}\" y1=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"#d62728\" stroke-width=\"2\"/>"
                     "<text x=\"{:.1f}\" y=\"{:.1f}\">LBS {:+.2f}% … {:+.2f}%</text>\n",
                     lx, lx + 24, ly - 4, ly - 4, lx + 30, ly, 100 * (clip.lbs_volume_ratio_min - 1),
                     100 * (clip.lbs_volume_ratio_max - 1));
  svg << fmt::format("<line x1=\"{:.1f}\" x2=\"{:.1f}\" y1=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"#1f77b4\" stroke-width=\"2\" "
                     "stroke-dasharray=\"6 3\"/><text x=\"{:.1f}\" y=\"{:.1f}\">corrected (max error {:.1e})</text>\n",
                     lx, lx + 24, ly + 14, ly + 14, lx + 30, ly + 18, clip.max_volume_error);
  svg << fmt::format("<text x=\"14\" y=\"{:.1f}\" transform=\"rotate(-90 14 {:.1f})\" text-anchor=\"middle\">"
                     "volume change (% of V0)</text>\n", p.y0 + p.plot_h / 2, p.y0 + p.plot_h / 2);
}

/// The panel of clip ci: its frame, grid, ticks and curves, then its legend.
void clip_panel(std::ostringstream& svg, const BakeSummary& s, std::size_t ci) {
  const ClipSummary& clip = s.clips[ci];
  const ClipCurves c = clip_curves(s, clip);
  const Panel p = panel_of(ci, c);
  svg << fmt::format("<text x=\"{}\" y=\"{:.1f}\" font-weight=\"bold\">{} ({} frames)</text>\n", p.x0, p.y0 - 6,
                     svg_escape(clip.name), clip.frames);
  svg << fmt::format("<rect x=\"{}\" y=\"{:.1f}\" width=\"{}\" height=\"{:.1f}\" fill=\"none\" stroke=\"#888\"/>\n",
                     p.x0, p.y0, p.plot_w, p.plot_h);
  for (double v = p.lo; v <= p.hi + p.step / 2; v += p.step) {
    svg << fmt::format("<line x1=\"{}\" x2=\"{}\" y1=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"#ddd\"/>"
                       "<text x=\"{}\" y=\"{:.1f}\" text-anchor=\"end\">{:g}%</text>\n",
                       p.x0, p.x0 + p.plot_w, p.py(v), p.py(v), p.x0 - 6, p.py(v) + 4, std::abs(v) < p.step / 2 ? 0.0 : v);
  }
  const double t_step = tick_step(p.t_hi - p.t_lo, 8);
  for (double time = std::ceil(p.t_lo / t_step) * t_step; time <= p.t_hi + t_step / 100; time += t_step)
    svg << fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\">{:g} s</text>\n", p.px(time),
                       p.y0 + p.plot_h + 16, time);
  auto polyline = [&](const std::vector<double>& v, const char* colour, const char* dash) {
    svg << fmt::format("<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"2\" stroke-dasharray=\"{}\" points=\"", colour, dash);
    for (std::size_t i = 0; i < v.size(); ++i) svg << fmt::format("{:.1f},{:.1f} ", p.px(c.t[i]), p.py(v[i]));
    svg << "\"/>\n";
  };
  polyline(c.lbs, "#d62728", "");
  polyline(c.corrected, "#1f77b4", "6 3");
  displacement_curve(svg, p, c);
  panel_legend(svg, p, clip);
}

/// One panel per clip: volume change in percent of V0 over time, LBS against corrected.
std::string volume_svg(const BakeSummary& s) {
  const int height = static_cast<int>(std::max<std::size_t>(s.clips.size(), 1)) * svg_panel + 40;
  std::ostringstream svg;
  svg << fmt::format("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\" "
                     "font-family=\"sans-serif\" font-size=\"12\">\n", svg_width, height, svg_width, height);
  svg << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  svg << fmt::format("<text x=\"{}\" y=\"22\" font-size=\"15\" font-weight=\"bold\">Volume over time: {}</text>\n", svg_left,
                     svg_escape(s.input.filename().string()));
  if (s.clips.empty()) svg << fmt::format("<text x=\"{}\" y=\"60\">no clip baked</text>\n", svg_left);
  for (std::size_t ci = 0; ci < s.clips.size(); ++ci) clip_panel(svg, s, ci);
  svg << "</svg>\n";
  return svg.str();
}

} // namespace

void write_reports(const BakeSummary& summary, const BakeOptions& options, const std::filesystem::path& out_dir,
                   std::vector<std::filesystem::path>& written) {
  const auto csv = out_dir / "frames.csv";
  write_file_atomically(csv, frames_csv(summary));
  written.push_back(csv);
  const auto svg = out_dir / "volume.svg";
  write_file_atomically(svg, volume_svg(summary));
  written.push_back(svg);
  nlohmann::json timing = {{"seconds", summary.seconds}};
  nlohmann::json clips = nlohmann::json::array();
  for (const auto& c : summary.clips)
    clips.push_back({{"name", c.name}, {"frames", c.frames}, {"correction_seconds", c.seconds}});
  timing["clips"] = clips;
  const MemoryPlan& m = summary.memory;
  timing["memory"] = {{"budget_bytes", m.budget}, {"estimated_peak_bytes", m.peak}, {"estimated_in_memory_bytes", m.in_memory},
                      {"spill", m.spill}, {"spill_bytes", m.spill ? m.spill_bytes : 0.0}, {"frames_in_flight", m.window},
                      {"threads", m.shape.threads}, {"welded_vertices", m.shape.welded_vertices}, {"frames", m.shape.frames}};
  const auto timing_file = out_dir / "timing.json";
  write_file_atomically(timing_file, timing.dump(2) + "\n");
  written.push_back(timing_file);
  const auto report = out_dir / "report.json";
  written.push_back(report);
  write_file_atomically(report, report_json(summary, options, written, out_dir).dump(2) + "\n");
}

} // namespace volskin::detail
