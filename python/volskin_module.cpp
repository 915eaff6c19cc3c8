// The Python module volskin._volskin (pybind11): the command-line tool run in-process (info, check,
// segment, bake with their options; python/volskin/__init__.py turns keyword arguments into them)
// and the per-frame correction (volskin::FrameCorrector) on numpy arrays. The GIL is released while
// volskin computes; volskin's errors become volskin.Error and its subclasses with the CLI's message.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <fmt/core.h>
#include <unistd.h>

#include "bake_options.hpp"
#include "commands.hpp"
#include "volskin/core/error.hpp"
#include "volskin/frame/frame_corrector.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/pipeline/morph_targets.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/rig/seams.hpp"
#include "volskin/core/rig/skinning.hpp"

namespace py = pybind11;
using namespace volskin;

namespace {

/// The CLI's command tree, as main.cpp builds it.
struct Cli {
  CLI::App app{"volskin"};
  int exit_code = exit_ok;
  Cli() {
    app.require_subcommand(1);
    app::add_info_command(app, exit_code);
    app::add_check_command(app, exit_code);
    app::add_segment_command(app, exit_code);
    app::add_bake_command(app, exit_code);
    app::add_batch_command(app, exit_code);
    app::require_finite_numbers(app);
  }
};

/// stdout (file descriptor 1) into a temporary file while it lives.
class CaptureStdout {
public:
  CaptureStdout() : file_(std::tmpfile()) {
    std::fflush(stdout);
    saved_ = ::dup(1);
    if (file_ && saved_ >= 0) ::dup2(::fileno(file_), 1);
  }
  std::string finish() {
    std::fflush(stdout);
    std::string text;
    if (saved_ >= 0) {
      ::dup2(saved_, 1);
      ::close(saved_);
      saved_ = -1;
    }
    if (file_) {
      std::rewind(file_);
      char buffer[65536];
      for (std::size_t n; (n = std::fread(buffer, 1, sizeof buffer, file_)) > 0;) text.append(buffer, n);
      std::fclose(file_);
      file_ = nullptr;
    }
    return text;
  }
  ~CaptureStdout() { finish(); }

private:
  std::FILE* file_;
  int saved_ = -1;
};

/// Runs `volskin ARGS…` in this process: (exit code, what it printed on stdout).
/// \throw volskin::Error as the CLI reports it (OptionError for what CLI11 rejects, with " (see --help)").
std::pair<int, std::string> run(std::vector<std::string> args) {
  py::gil_scoped_release release;
  Cli cli;
  std::vector<std::string> reversed(args.rbegin(), args.rend());
  CaptureStdout capture;
  try {
    cli.app.parse(reversed);
  } catch (const CLI::ParseError& e) {
    capture.finish();
    std::string what = e.what();
    std::replace(what.begin(), what.end(), '\n', ' ');
    throw OptionError(what + " (see --help)");
  }
  return {cli.exit_code, capture.finish()};
}

/// CLI11's help text of one command.
std::string help(const std::string& command) {
  Cli cli;
  return cli.app.get_subcommand(command)->help();
}

BakeOptions parse_bake_flags(const std::vector<std::string>& args) {
  CLI::App cmd{"volskin"};
  app::BakeFlags flags;
  flags.add_to(cmd);
  std::vector<std::string> reversed(args.rbegin(), args.rend());
  try {
    cmd.parse(reversed);
  } catch (const CLI::ParseError& e) {
    std::string what = e.what();
    std::replace(what.begin(), what.end(), '\n', ' ');
    throw OptionError(what + " (see --help)");
  }
  return flags.resolve();
}

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

Array to_array(const Positions& p) {
  Array out({static_cast<py::ssize_t>(p.size()), py::ssize_t{3}});
  double* d = out.mutable_data();
  for (std::size_t i = 0; i < p.size(); ++i) d[3 * i] = p.x[i], d[3 * i + 1] = p.y[i], d[3 * i + 2] = p.z[i];
  return out;
}

Positions from_array(const Array& a, std::size_t n, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != 3 || static_cast<std::size_t>(a.shape(0)) != n)
    throw OptionError(fmt::format("{}: expected an array of shape ({}, 3), got {}", what, n,
                                  py::str(py::make_tuple(a.attr("shape"))).cast<std::string>()));
  Positions p;
  p.resize(n);
  const double* d = a.data();
  for (std::size_t i = 0; i < n; ++i) p.x[i] = d[3 * i], p.y[i] = d[3 * i + 1], p.z[i] = d[3 * i + 2];
  return p;
}

/// A loaded character with its correction model, corrected frame by frame.
class PyCharacter {
public:
  PyCharacter(const std::string& path, const std::vector<std::string>& args) {
    py::gil_scoped_release release;
    options_ = parse_bake_flags(args);
    asset_ = std::make_unique<Asset>(load_gltf(path, {.asset_root = options_.asset_root}));
    // As the bake does (--seams weld, the default): render copies of one welded vertex skinned alike.
    if (options_.seams == SeamPolicy::weld) weld_seam_weights(*asset_);
    corrector_ = std::make_unique<FrameCorrector>(*asset_, FrameOptions{.model = options_.model, .skinning = options_.skinning},
                                                  build_models_exact, &warnings_);
  }

  /// A character from a host's arrays (a DCC's mesh): one skinned node, the joints' bind matrices
  /// identity, so rest positions are the bind shape in world space and joint matrices map it to the pose.
  PyCharacter(std::unique_ptr<Asset> asset, const std::vector<std::string>& args) {
    py::gil_scoped_release release;
    options_ = parse_bake_flags(args);
    asset_ = std::move(asset);
    corrector_ = std::make_unique<FrameCorrector>(*asset_, FrameOptions{.model = options_.model, .skinning = options_.skinning},
                                                  build_models_exact, &warnings_);
  }

  static std::unique_ptr<PyCharacter> from_arrays(const Array& positions, const py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>& triangles,
                                                  const py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>& joints,
                                                  const Array& weights, const std::string& name, const std::vector<std::string>& args,
                                                  const std::vector<std::string>& joint_names) {
    auto asset = std::make_unique<Asset>();
    asset->path = name;
    const auto bad = [&](const std::string& what) { return InputError(name, what); };
    if (positions.ndim() != 2 || positions.shape(1) != 3 || positions.shape(0) == 0)
      throw bad("positions: expected an array of shape (n, 3)");
    const auto n = static_cast<std::size_t>(positions.shape(0));
    if (triangles.ndim() != 2 || triangles.shape(1) != 3 || triangles.shape(0) == 0)
      throw bad("triangles: expected an array of shape (m, 3)");
    if (joints.ndim() != 2 || weights.ndim() != 2 || static_cast<std::size_t>(joints.shape(0)) != n ||
        joints.shape(0) != weights.shape(0) || joints.shape(1) != weights.shape(1) || joints.shape(1) == 0)
      throw bad(fmt::format("joints, weights: expected two arrays of shape ({}, w)", n));
    Mesh mesh;
    mesh.name = name;
    mesh.positions = from_array(positions, n, "positions");
    for (const double* c : {mesh.positions.x.data(), mesh.positions.y.data(), mesh.positions.z.data()})
      for (std::size_t i = 0; i < n; ++i)
        if (!std::isfinite(c[i])) throw bad(fmt::format("positions: vertex {} is not finite", i));
    const std::int64_t* t = triangles.data();
    for (py::ssize_t f = 0; f < triangles.shape(0); ++f) {
      Triangle tri{};
      for (int k = 0; k < 3; ++k) {
        const std::int64_t v = t[3 * f + k];
        if (v < 0 || static_cast<std::size_t>(v) >= n) throw bad(fmt::format("triangles[{}]: vertex {} out of range (0 … {})", f, v, n - 1));
        tri[static_cast<std::size_t>(k)] = static_cast<std::int32_t>(v);
      }
      mesh.triangles.push_back(tri);
    }
    const int width = static_cast<int>(joints.shape(1));
    std::int64_t max_joint = 0;
    mesh.influences.width = width;
    for (std::size_t i = 0; i < n; ++i) {
      double sum = 0;
      for (int k = 0; k < width; ++k) {
        const auto slot = i * static_cast<std::size_t>(width) + static_cast<std::size_t>(k);
        const double w = weights.data()[slot];
        const std::int64_t j = joints.data()[slot];
        if (!(w >= 0) || !std::isfinite(w) || j < 0 || j > 65535)
          throw bad(fmt::format("vertex {}: influence {} has joint {} and weight {}", i, k, j, w));
        sum += w;
        max_joint = std::max(max_joint, j);
      }
      if (!(sum > 0)) throw bad(fmt::format("vertex {}: its weights sum to 0", i));
      for (int k = 0; k < width; ++k) {
        const auto slot = i * static_cast<std::size_t>(width) + static_cast<std::size_t>(k);
        mesh.influences.joint.push_back(static_cast<std::int32_t>(joints.data()[slot]));
        mesh.influences.weight.push_back(weights.data()[slot] / sum);
      }
    }
    mesh.primitives.push_back({.primitive = 0, .first_vertex = 0, .vertex_count = n, .first_triangle = 0,
                               .triangle_count = mesh.triangles.size()});
    asset->meshes.push_back(std::move(mesh));
    Skin skin;
    skin.name = name;
    Node node;
    node.name = name;
    node.mesh = 0;
    node.skin = 0;
    asset->nodes.push_back(node);
    asset->roots.push_back(0);
    for (std::int64_t j = 0; j <= max_joint; ++j) {
      Node joint;
      joint.name = static_cast<std::size_t>(j) < joint_names.size() ? joint_names[static_cast<std::size_t>(j)]
                                                                    : fmt::format("joint{}", j);
      skin.joints.push_back(static_cast<int>(asset->nodes.size()));
      skin.inverse_bind.push_back(Eigen::Matrix4d::Identity());
      asset->roots.push_back(static_cast<int>(asset->nodes.size()));
      asset->nodes.push_back(joint);
    }
    asset->skins.push_back(std::move(skin));
    return std::make_unique<PyCharacter>(std::move(asset), args);
  }

  std::vector<std::string> clips() const {
    std::vector<std::string> out;
    for (std::size_t c = 0; c < asset_->clips.size(); ++c) out.push_back(clip_display_name(*asset_, c));
    return out;
  }
  std::size_t clip_index(const py::object& clip) const {
    if (py::isinstance<py::int_>(clip)) {
      const auto c = clip.cast<long>();
      if (c < 0 || static_cast<std::size_t>(c) >= asset_->clips.size())
        throw InputError(asset_->path, fmt::format("no clip {} ({} clips)", c, asset_->clips.size()));
      return static_cast<std::size_t>(c);
    }
    const auto name = clip.cast<std::string>();
    const auto names = clips();
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) {
      std::string available;
      for (const auto& n : names) available += (available.empty() ? "" : ", ") + n;
      throw InputError(asset_->path, fmt::format("no clip named '{}' (clips: {})", name, available.empty() ? "none" : available));
    }
    return static_cast<std::size_t>(it - names.begin());
  }
  std::vector<double> frame_times(const py::object& clip, double fps) const {
    return volskin::frame_times(*asset_, clip_index(clip), fps);
  }
  std::size_t parts() const { return corrector_->character().parts.size(); }
  std::size_t check_part(std::size_t part) const {
    if (part >= parts()) throw OptionError(fmt::format("part {}: the character has {} skinned part(s)", part, parts()));
    return part;
  }

  Array result(std::size_t part) {
    Positions out;
    {
      py::gil_scoped_release release;
      corrector_->corrected(part, out);
    }
    return to_array(out);
  }

  Array correct(const py::object& clip, double time, std::size_t part) {
    check_part(part);
    const Clip* c = clip.is_none() ? nullptr : &asset_->clips[clip_index(clip)];
    {
      py::gil_scoped_release release;
      corrector_->correct(c, time);
      ++frames_corrected_;
    }
    return result(part);
  }

  std::vector<std::vector<Affine>> joints_from(const py::list& joints) const {
    if (joints.size() != parts())
      throw OptionError(fmt::format("joints: expected one array per skinned part ({}), got {}", parts(), joints.size()));
    std::vector<std::vector<Affine>> out(parts());
    for (std::size_t p = 0; p < parts(); ++p) {
      const Array a = joints[p].cast<Array>();
      const std::size_t k = corrector_->joint_count(p);
      if (a.ndim() != 3 || static_cast<std::size_t>(a.shape(0)) != k || (a.shape(1) != 3 && a.shape(1) != 4) || a.shape(2) != 4)
        throw OptionError(fmt::format("joints[{}]: expected an array of shape ({}, 3, 4) or ({}, 4, 4)", p, k, k));
      const double* d = a.data();
      const auto rows = static_cast<std::size_t>(a.shape(1));
      out[p].resize(k);
      for (std::size_t j = 0; j < k; ++j) std::copy(d + j * rows * 4, d + j * rows * 4 + 12, out[p][j].begin());
    }
    return out;
  }

  Array correct_joints(const py::list& joints, std::size_t part) {
    check_part(part);
    const auto matrices = joints_from(joints);
    {
      py::gil_scoped_release release;
      corrector_->correct_joints(matrices);
      ++frames_corrected_;
    }
    return result(part);
  }

  Array correct_positions(const py::object& positions, const py::object& joints, std::size_t part) {
    check_part(part);
    std::vector<Positions> posed;
    const py::list list = py::isinstance<py::list>(positions) ? positions.cast<py::list>() : py::list(py::make_tuple(positions));
    if (list.size() != parts())
      throw OptionError(fmt::format("positions: expected one array per skinned part ({}), got {}", parts(), list.size()));
    for (std::size_t p = 0; p < parts(); ++p)
      posed.push_back(from_array(list[p].cast<Array>(), corrector_->vertex_count(p), "positions"));
    std::vector<std::vector<Affine>> matrices;
    if (!joints.is_none()) matrices = joints_from(joints.cast<py::list>());
    {
      py::gil_scoped_release release;
      corrector_->correct_positions(posed, matrices);
      ++frames_corrected_;
    }
    return result(part);
  }

  Array base(std::size_t part) { return to_array(corrector_->base(check_part(part))); }

  py::dict volumes(std::size_t part) const {
    const PartFrame f = corrector_->frame(check_part(part));
    py::dict d;
    py::list names;
    for (const auto& r : corrector_->models()[part].regions()) names.append(r.name);
    d["regions"] = names;
    d["rest"] = corrector_->targets()[part];
    d["target"] = f.result->target;
    d["before"] = f.result->volume_before;
    d["after"] = f.result->volume_after;
    d["corrected"] = f.corrected_any;
    d["contact_lowered"] = f.contact->lowered;
    d["added_pairs"] = f.contact->measured ? py::object(py::int_(f.contact->added_pairs)) : py::object(py::none());
    return d;
  }

  /// Joint matrices of the last frame: (k, 3, 4).
  py::array_t<double> joints(std::size_t part) const {
    const auto j = corrector_->frame_joints(check_part(part));
    py::array_t<double> out({static_cast<py::ssize_t>(j.size()), py::ssize_t{3}, py::ssize_t{4}});
    double* d = out.mutable_data();
    for (std::size_t k = 0; k < j.size(); ++k) std::copy(j[k].begin(), j[k].end(), d + 12 * k);
    return out;
  }

  /// The welded surface: triangles (m, 3) int32 and the welded vertex of each render vertex (n,).
  py::dict topology(std::size_t part) const {
    const Topology& t = corrector_->character().parts[check_part(part)].topology;
    py::array_t<std::int32_t> triangles({static_cast<py::ssize_t>(t.triangles.size()), py::ssize_t{3}});
    std::copy(&t.triangles.front()[0], &t.triangles.front()[0] + 3 * t.triangles.size(), triangles.mutable_data());
    py::dict d;
    d["triangles"] = triangles;
    d["render_to_welded"] = py::array_t<std::int32_t>(static_cast<py::ssize_t>(t.render_to_welded.size()), t.render_to_welded.data());
    return d;
  }

  std::vector<std::string> warnings() const { return warnings_; }
  const FrameCorrector& corrector() const { return *corrector_; }
  const BakeOptions& options() const { return options_; }
  /// How many frames were corrected so far (correct, correct_joints, correct_positions).
  std::size_t frames_corrected() const { return frames_corrected_; }
  std::size_t vertex_count(std::size_t part) const { return corrector_->vertex_count(check_part(part)); }
  std::size_t joint_count(std::size_t part) const { return corrector_->joint_count(check_part(part)); }

private:
  BakeOptions options_;
  std::size_t frames_corrected_ = 0;
  std::unique_ptr<Asset> asset_;
  std::unique_ptr<FrameCorrector> corrector_;
  std::vector<std::string> warnings_;
};

/// Corrective morph targets of one part, recorded frame by frame and compressed as the bake's glTF
/// output is (compress_corrections: the same targets and weights for the same frames).
class PyCorrectiveTargets {
public:
  PyCorrectiveTargets(const PyCharacter& character, std::size_t frames, std::size_t part)
      : character_(character), part_(character.check_part(part)),
        store_(character.corrector().character().parts[part].topology.vertex_count(), frames) {
    if (character.options().skinning == Skinning::dqs)
      throw OptionError("corrective targets: they are applied before linear blend skinning, and this character "
                        "is skinned with --skinning dqs (use lbs, or give the host's posed positions to a "
                        "character made with skinning lbs)");
  }

  std::size_t frames() const { return store_.frames(); }
  std::size_t recorded() const { return recorded_; }

  /// Records the character's last corrected frame: its correction in bind space.
  std::size_t add() {
    if (character_.frames_corrected() == 0) throw OptionError("corrective targets: no frame corrected yet");
    if (recorded_ == store_.frames())
      throw OptionError(fmt::format("corrective targets: all {} frames are recorded", store_.frames()));
    std::size_t near_singular = 0;
    {
      py::gil_scoped_release release;
      const FrameCorrector& corrector = character_.corrector();
      const PartFrame frame = corrector.frame(part_);
      blended_linear(corrector.character().parts[part_].welded_influences, corrector.frame_joints(part_), blended_);
      near_singular = bind_space_correction(blended_, *frame.corrected, *frame.lbs, delta_);
      store_.write_frame(recorded_++, delta_);
    }
    near_singular_ += near_singular;
    return near_singular;
  }

  py::dict compress(const std::vector<std::size_t>& clip_frames, double tolerance, int max_targets) {
    std::size_t total = 0;
    for (const auto f : clip_frames) total += f;
    if (recorded_ != store_.frames() || total != recorded_)
      throw OptionError(fmt::format("corrective targets: {} of {} frames recorded, clip_frames sum to {}", recorded_,
                                    store_.frames(), total));
    if (!(tolerance >= 0) || max_targets < 0)
      throw OptionError(fmt::format("corrective targets: tolerance {} and max_targets {} must not be negative", tolerance,
                                    max_targets));
    const Topology& topology = character_.corrector().character().parts[part_].topology;
    CorrectiveFrames frames;
    frames.render_to_welded = topology.render_to_welded;
    frames.scale = bounding_diagonal(topology.rest);
    frames.frames = &store_;
    for (std::size_t c = 0; c < clip_frames.size(); ++c) {
      auto& clip = frames.clips.emplace_back();
      clip.clip = static_cast<int>(c);
      for (std::size_t f = 0; f < clip_frames[c]; ++f) clip.times.push_back(static_cast<double>(f));
    }
    CompressedCorrections compressed;
    {
      py::gil_scoped_release release;
      compressed = compress_corrections(std::span<const CorrectiveFrames>(&frames, 1),
                                        {.tolerance = tolerance, .max_targets = max_targets});
    }
    const MorphTargets& targets = compressed.targets[0];
    const auto k = static_cast<py::ssize_t>(targets.targets.size());
    const auto n = static_cast<py::ssize_t>(topology.render_to_welded.size());
    py::array_t<float> render({k, n, py::ssize_t{3}});
    float* out = render.mutable_data();
    for (py::ssize_t t = 0; t < k; ++t)
      for (py::ssize_t i = 0; i < n; ++i) {
        const auto w = static_cast<std::size_t>(topology.render_to_welded[static_cast<std::size_t>(i)]);
        std::copy_n(targets.targets[static_cast<std::size_t>(t)].data() + 3 * w, 3, out + 3 * (t * n + i));
      }
    py::list weights;
    for (const auto& clip : targets.clips) {
      py::array_t<float> w({static_cast<py::ssize_t>(clip.weights.size()), k});
      for (std::size_t f = 0; f < clip.weights.size(); ++f)
        std::copy(clip.weights[f].begin(), clip.weights[f].end(), w.mutable_data() + static_cast<py::ssize_t>(f) * k);
      weights.append(w);
    }
    py::dict d;
    d["targets"] = render;
    d["weights"] = weights;
    d["count"] = compressed.meshes[0].targets;
    d["max_error"] = compressed.meshes[0].max_error;
    d["met_tolerance"] = compressed.meshes[0].met_tolerance;
    d["scale"] = frames.scale;
    d["tolerance"] = tolerance;
    d["near_singular"] = near_singular_;
    d["warnings"] = compressed.warnings;
    return d;
  }

private:
  const PyCharacter& character_;
  std::size_t part_;
  CorrectionStore store_;
  std::size_t recorded_ = 0, near_singular_ = 0;
  std::vector<double> blended_;
  Positions delta_;
};

} // namespace

PYBIND11_MODULE(_volskin, m) {
  m.doc() = "volskin's C++ core: the command-line tool in-process and the per-frame correction.";
  auto error = py::register_exception<Error>(m, "Error", PyExc_RuntimeError);
  py::register_exception<InputError>(m, "InputError", error.ptr());
  py::register_exception<OptionError>(m, "OptionError", error.ptr());
  py::register_exception<OutputError>(m, "OutputError", error.ptr());
  m.def("run", &run, py::arg("args"),
        "Runs `volskin ARGS...` in this process (GIL released): (exit code, its stdout).");
  m.def("help", &help, py::arg("command"), "The command-line help of one volskin command.");
  py::class_<PyCharacter>(m, "Character")
      .def(py::init<const std::string&, const std::vector<std::string>&>(), py::arg("path"), py::arg("args"))
      .def_static("from_arrays", &PyCharacter::from_arrays, py::arg("positions"), py::arg("triangles"), py::arg("joints"),
                  py::arg("weights"), py::arg("name"), py::arg("args"), py::arg("joint_names") = std::vector<std::string>{})
      .def_property_readonly("clips", &PyCharacter::clips)
      .def_property_readonly("parts", &PyCharacter::parts)
      .def_property_readonly("warnings", &PyCharacter::warnings)
      .def("frame_times", &PyCharacter::frame_times, py::arg("clip"), py::arg("fps") = 30.0)
      .def("vertex_count", &PyCharacter::vertex_count, py::arg("part") = 0)
      .def("joint_count", &PyCharacter::joint_count, py::arg("part") = 0)
      .def("correct", &PyCharacter::correct, py::arg("clip"), py::arg("time"), py::arg("part") = 0)
      .def("correct_joints", &PyCharacter::correct_joints, py::arg("joints"), py::arg("part") = 0)
      .def("correct_positions", &PyCharacter::correct_positions, py::arg("positions"), py::arg("joints") = py::none(),
           py::arg("part") = 0)
      .def("base", &PyCharacter::base, py::arg("part") = 0)
      .def("joints", &PyCharacter::joints, py::arg("part") = 0)
      .def("topology", &PyCharacter::topology, py::arg("part") = 0)
      .def("volumes", &PyCharacter::volumes, py::arg("part") = 0);
  py::class_<PyCorrectiveTargets>(m, "CorrectiveTargets")
      .def(py::init<const PyCharacter&, std::size_t, std::size_t>(), py::arg("character"), py::arg("frames"),
           py::arg("part") = 0, py::keep_alive<1, 2>())
      .def_property_readonly("frames", &PyCorrectiveTargets::frames)
      .def_property_readonly("recorded", &PyCorrectiveTargets::recorded)
      .def("add", &PyCorrectiveTargets::add)
      .def("compress", &PyCorrectiveTargets::compress, py::arg("clip_frames"), py::arg("tolerance") = MorphBakeOptions{}.tolerance,
           py::arg("max_targets") = MorphBakeOptions{}.max_targets);
}
