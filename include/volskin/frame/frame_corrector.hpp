#pragma once
// One frame in, its volume-corrected positions out: the entry point for a host application (a DCC,
// a game tool, a Python script) that poses a character itself. Built without CGAL, OpenMesh or the
// preview page (target volskin::frame); the CGAL-dependent parts of a model (a saved RegionMesh, the
// SDF segmentation, exact contact checks) come in through a ModelBuilder from volskin::pipeline
// (make_frame_corrector in volskin/pipeline/bake.hpp's library).
//
// Per frame it does what a bake does (FramePipeline): the skinning base (LBS or DQS, from a clip's
// pose, from joint matrices, or posed positions the host computed), contact handling, the exact
// volume correction of every region toward T_r = V_base + S_r (V0_r − V_base) with V0_r the bind
// volumes (or targets set with set_targets). Contact is decided per frame (`--contact-scope frame`);
// without an exact query (volskin::frame alone) its proximity stage only.
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "volskin/core/rig/asset.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/frame/correction_model.hpp"

namespace volskin {

/// Everything a frame's correction is decided by (the bake's model, skinning and labels).
/// The asset is corrected with the influences it holds: to match a bake with `--seams weld` (the
/// default), call weld_seam_weights (seams.hpp) on it first, as bake() and the Python module do.
struct FrameOptions {
  ModelOptions model{};                ///< components, regions, γ, per-region settings, corrector, contact
  Skinning skinning = Skinning::lbs;   ///< the base corrected when the frame is posed by volskin
  /// Per part (Character::parts order): labels resolved by the host, or empty for
  /// model.segment / one region per component. Used by the default builder only.
  std::vector<RegionLabels> labels{};
};

/// Builds the models of every part (e.g. build_models of volskin::pipeline, with CGAL).
using ModelBuilder = std::function<std::vector<CorrectionModel>(const Asset& asset, const Character& character,
                                                                const FrameOptions& options,
                                                                std::vector<std::string>& warnings)>;

/// The models CorrectionModel::build_labelled gives without CGAL (the default ModelBuilder).
std::vector<CorrectionModel> build_models_labelled(const Asset& asset, const Character& character,
                                                   const FrameOptions& options, std::vector<std::string>& warnings);

/// build_models of volskin::pipeline as a ModelBuilder (saved RegionMesh, SDF segmentation, exact
/// contact checks; FrameOptions::labels are not used). Defined in volskin::pipeline, which links CGAL.
std::vector<CorrectionModel> build_models_exact(const Asset& asset, const Character& character,
                                                const FrameOptions& options, std::vector<std::string>& warnings);

/// Corrects single frames of one character. Not thread-safe: one instance per thread.
class FrameCorrector {
public:
  /// Welds the asset (build_character) and builds its models. `asset` must outlive the corrector.
  /// Findings worth a user's attention go to `warnings` (when given).
  /// \throw OptionError, InputError as CorrectionModel::build_labelled (or `build`) does.
  FrameCorrector(const Asset& asset, const FrameOptions& options = {}, const ModelBuilder& build = {},
                 std::vector<std::string>* warnings = nullptr);
  /// Moves the corrector (the asset stays referenced).
  FrameCorrector(FrameCorrector&&) noexcept;
  /// Moves the corrector (the asset stays referenced).
  FrameCorrector& operator=(FrameCorrector&&) noexcept;
  /// Frees the models and per-frame buffers.
  ~FrameCorrector();

  /// The welded character (parts, topology, render → welded maps).
  const Character& character() const;
  /// The model of every part.
  std::span<const CorrectionModel> models() const;
  /// Joint count of part p's skin: the size correct_joints expects for it.
  std::size_t joint_count(std::size_t part) const;
  /// Render vertex count of part p (the mesh's vertices, primitives concatenated).
  std::size_t vertex_count(std::size_t part) const;

  /// Per part, per region: the volumes V0_r corrected toward (world units); the bind volumes by default.
  std::span<const std::vector<double>> targets() const;
  /// Replaces the targets (e.g. a rest reference of the host's). \pre the shape of targets().
  void set_targets(std::vector<std::vector<double>> targets);

  /// Poses the character at time t (seconds) of `clip` (nullptr: the file's default pose), skins it
  /// with FrameOptions::skinning and corrects it.
  void correct(const Clip* clip, double t);
  /// Skins every part with `joints[p]` (world matrices J_k · IBM_k of its skin's joints, row-major
  /// 3 × 4) and corrects it. \pre one entry per part, joint_count(p) matrices each.
  void correct_joints(std::span<const std::vector<Affine>> joints);
  /// Corrects posed render positions a host computed (world space, vertex_count(p) each, one entry
  /// per part). Anchors and origin follow `joints` when given (as for correct_joints), else the
  /// file's default pose. Weld groups take their representative render vertex's position.
  void correct_positions(std::span<const Positions> posed, std::span<const std::vector<Affine>> joints = {});

  /// Render positions of part p after the last correct*: the base plus each vertex's welded
  /// displacement (what a PC2 cache stores, before its float32 cast).
  void corrected(std::size_t part, Positions& out) const;
  /// The skinning base's render positions of part p (world space) in the last frame.
  const Positions& base(std::size_t part) const;
  /// Joint matrices of part p's skin in the last frame (as correct_joints takes them).
  std::span<const Affine> frame_joints(std::size_t part) const;
  /// Welded results of part p in the last frame: volumes, status, contact (FramePipeline::part).
  PartFrame frame(std::size_t part) const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

} // namespace volskin
