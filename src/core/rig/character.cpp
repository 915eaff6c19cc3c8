#include "volskin/core/rig/character.hpp"

#include <algorithm>
#include <cassert>

#include "volskin/core/rig/skinning.hpp"
#include "volskin/core/mesh/volume.hpp"

namespace volskin {

namespace {

/// What load_gltf guarantees of a skinned node (it rejects files that break it, naming the element).
[[maybe_unused]] bool consistent(const Asset& asset, const Node& n) {
  const Mesh& mesh = asset.meshes[static_cast<std::size_t>(n.mesh)];
  const Skin& skin = asset.skins[static_cast<std::size_t>(n.skin)];
  const std::size_t nv = mesh.positions.size();
  const Influences& inf = mesh.influences;
  return mesh.positions.y.size() == nv && mesh.positions.z.size() == nv && inf.width > 0 && inf.size() == nv &&
         inf.joint.size() == inf.weight.size() && skin.inverse_bind.size() == skin.joints.size() &&
         std::all_of(inf.joint.begin(), inf.joint.end(),
                     [&](std::int32_t j) { return j >= 0 && static_cast<std::size_t>(j) < skin.joints.size(); }) &&
         std::all_of(mesh.morph_targets.begin(), mesh.morph_targets.end(),
                     [&](const Positions& d) { return d.size() == nv; }) &&
         (!mesh.gamma || mesh.gamma->size() == nv);
}

bool weld_is_consistent(const Mesh& mesh, const Topology& topo) {
  const Influences& inf = mesh.influences;
  const auto width = static_cast<std::size_t>(inf.width);
  for (std::size_t r = 0; r < topo.render_to_welded.size(); ++r) {
    const auto rep = static_cast<std::size_t>(topo.representative[static_cast<std::size_t>(topo.render_to_welded[r])]);
    if (rep == r) continue;
    for (std::size_t s = 0; s < width; ++s)
      if (inf.joint[r * width + s] != inf.joint[rep * width + s] || inf.weight[r * width + s] != inf.weight[rep * width + s])
        return false;
    for (const Positions& d : mesh.morph_targets)
      if (d.x[r] != d.x[rep] || d.y[r] != d.y[rep] || d.z[r] != d.z[rep]) return false;
  }
  return true;
}

Positions gather(const Positions& render, const std::vector<std::int32_t>& representative) {
  Positions out;
  out.resize(representative.size());
  for (std::size_t w = 0; w < representative.size(); ++w) out.set(w, render[static_cast<std::size_t>(representative[w])]);
  return out;
}

/// Morph targets (when active, into the scratch `morphed`), then LBS or DQS of rest into out.
void skin_frame(const Positions& rest, std::span<const Positions> targets, std::span<const double> weights,
                bool morphs_active, const Influences& influences, std::span<const Affine> joints, bool dqs,
                Positions& morphed, Positions& out) {
  const Positions* source = &rest;
  if (morphs_active) {
    apply_morph_targets(rest, targets, weights, morphed);
    source = &morphed;
  }
  if (dqs)
    skin_dqs(*source, influences, joints, out);
  else
    skin_lbs(*source, influences, joints, out);
}

} // namespace

Character build_character(const Asset& asset) {
  Character character;
  character.node_order = topological_order(asset);
  for (int node : asset.skinned_nodes()) {
    const Node& n = asset.nodes[static_cast<std::size_t>(node)];
    assert(consistent(asset, n));
    const Mesh& mesh = asset.meshes[static_cast<std::size_t>(n.mesh)];
    CharacterPart part;
    part.node = node;
    part.mesh = n.mesh;
    part.skin = n.skin;
    part.topology = weld(mesh.positions, mesh.triangles);
    const Topology& topo = part.topology;

    const auto width = static_cast<std::size_t>(mesh.influences.width);
    part.welded_influences.width = mesh.influences.width;
    part.welded_influences.joint.resize(topo.vertex_count() * width);
    part.welded_influences.weight.resize(topo.vertex_count() * width);
    for (std::size_t w = 0; w < topo.vertex_count(); ++w) {
      const auto r = static_cast<std::size_t>(topo.representative[w]);
      for (std::size_t s = 0; s < width; ++s) {
        part.welded_influences.joint[w * width + s] = mesh.influences.joint[r * width + s];
        part.welded_influences.weight[w * width + s] = mesh.influences.weight[r * width + s];
      }
    }
    if (mesh.gamma) {
      part.welded_gamma.resize(topo.vertex_count());
      for (std::size_t w = 0; w < topo.vertex_count(); ++w)
        part.welded_gamma[w] = (*mesh.gamma)[static_cast<std::size_t>(topo.representative[w])];
    }
    part.weld_consistent = weld_is_consistent(mesh, topo);
    part.volume_scale = bind_volume_scale(asset, node);

    std::vector<std::vector<std::int32_t>> faces(topo.components.size());
    for (std::size_t f = 0; f < topo.triangles.size(); ++f)
      faces[static_cast<std::size_t>(topo.face_component[f])].push_back(static_cast<std::int32_t>(f));
    part.component_stored_volume.resize(topo.components.size());
    std::vector<Triangle> tris;
    for (std::size_t c = 0; c < faces.size(); ++c) {
      tris.clear();
      for (std::int32_t f : faces[c]) tris.push_back(topo.triangles[static_cast<std::size_t>(f)]);
      part.component_stored_volume[c] = signed_volume(topo.rest, tris, vertex_centroid(topo.rest, tris));
    }
    character.parts.push_back(std::move(part));
  }
  return character;
}

struct FrameEvaluator::Impl {
  struct PartState {
    std::vector<Positions> welded_targets;  ///< morph deltas per welded vertex
    Positions morphed;                      ///< welded rest + morph deltas
    Positions welded;                       ///< skinned welded positions
    Positions render_morphed;
    Positions render;
    std::vector<Affine> joints;
    bool morphs_active = false;
    bool render_valid = false;
  };

  const Asset& asset;
  const Character& character;
  Pose rest_pose;
  Pose pose;
  std::vector<Eigen::Matrix4d> world;
  std::vector<PartState> parts;
  bool dqs = false;

  Impl(const Asset& a, const Character& c)
      : asset(a), character(c), rest_pose(default_pose(a)), pose(rest_pose), world(a.nodes.size()),
        parts(c.parts.size()) {
    for (std::size_t p = 0; p < parts.size(); ++p) {
      const CharacterPart& cp = c.parts[p];
      const Mesh& mesh = a.meshes[static_cast<std::size_t>(cp.mesh)];
      PartState& s = parts[p];
      for (const Positions& d : mesh.morph_targets) s.welded_targets.push_back(gather(d, cp.topology.representative));
      s.morphed = cp.topology.rest;
      s.welded.resize(cp.topology.vertex_count());
      s.render_morphed = mesh.positions;
      s.render.resize(mesh.positions.size());
      s.joints.resize(a.skins[static_cast<std::size_t>(cp.skin)].joints.size());
    }
  }

  static bool any_nonzero(const std::vector<double>& w) {
    for (double v : w)
      if (v != 0.0) return true;
    return false;
  }

  void evaluate(const Clip* clip, double t, bool use_dqs) {
    pose = rest_pose;
    if (clip) apply_clip(*clip, t, pose);
    world_matrices(asset, pose, character.node_order, world);
    dqs = use_dqs;
    for (std::size_t p = 0; p < parts.size(); ++p) {
      const CharacterPart& cp = character.parts[p];
      PartState& s = parts[p];
      joint_matrices(asset, asset.skins[static_cast<std::size_t>(cp.skin)], world, s.joints);
      const auto& weights = pose.weights[static_cast<std::size_t>(cp.node)];
      s.morphs_active = !s.welded_targets.empty() && any_nonzero(weights);
      skin_frame(cp.topology.rest, s.welded_targets, weights, s.morphs_active, cp.welded_influences, s.joints, dqs,
                 s.morphed, s.welded);
      s.render_valid = false;
    }
  }

  void evaluate_joints(std::span<const std::vector<Affine>> joints, bool use_dqs) {
    pose = rest_pose;
    dqs = use_dqs;
    for (std::size_t p = 0; p < parts.size(); ++p) {
      const CharacterPart& cp = character.parts[p];
      PartState& s = parts[p];
      assert(joints[p].size() == s.joints.size());
      std::copy(joints[p].begin(), joints[p].end(), s.joints.begin());
      const auto& weights = pose.weights[static_cast<std::size_t>(cp.node)];
      s.morphs_active = !s.welded_targets.empty() && any_nonzero(weights);
      skin_frame(cp.topology.rest, s.welded_targets, weights, s.morphs_active, cp.welded_influences, s.joints, dqs,
                 s.morphed, s.welded);
      s.render_valid = false;
    }
  }

  void set_render(std::size_t p, const Positions& posed) {
    PartState& s = parts[p];
    const Topology& topology = character.parts[p].topology;
    assert(posed.size() == s.render.size());
    for (std::size_t v = 0; v < topology.vertex_count(); ++v) {
      const auto r = static_cast<std::size_t>(topology.representative[v]);
      s.welded.x[v] = posed.x[r], s.welded.y[v] = posed.y[r], s.welded.z[v] = posed.z[r];
    }
    std::copy(posed.x.begin(), posed.x.end(), s.render.x.begin());
    std::copy(posed.y.begin(), posed.y.end(), s.render.y.begin());
    std::copy(posed.z.begin(), posed.z.end(), s.render.z.begin());
    s.render_valid = true;
  }

  const Positions& render(std::size_t p) {
    PartState& s = parts[p];
    if (s.render_valid) return s.render;
    const CharacterPart& cp = character.parts[p];
    if (cp.weld_consistent) {
      scatter_to_render(cp.topology, s.welded, s.render);
    } else {
      const Mesh& mesh = asset.meshes[static_cast<std::size_t>(cp.mesh)];
      skin_frame(mesh.positions, mesh.morph_targets, pose.weights[static_cast<std::size_t>(cp.node)], s.morphs_active,
                 mesh.influences, s.joints, dqs, s.render_morphed, s.render);
    }
    s.render_valid = true;
    return s.render;
  }
};

FrameEvaluator::FrameEvaluator(const Asset& asset, const Character& character)
    : impl_(std::make_unique<Impl>(asset, character)) {}

FrameEvaluator::~FrameEvaluator() = default;

void FrameEvaluator::evaluate(const Clip* clip, double t, bool dqs) { impl_->evaluate(clip, t, dqs); }

void FrameEvaluator::evaluate_joints(std::span<const std::vector<Affine>> joints, bool dqs) {
  impl_->evaluate_joints(joints, dqs);
}

void FrameEvaluator::set_render(std::size_t part, const Positions& posed) { impl_->set_render(part, posed); }

const Positions& FrameEvaluator::welded(std::size_t part) const { return impl_->parts[part].welded; }

const Positions& FrameEvaluator::render(std::size_t part) { return impl_->render(part); }

std::span<const Affine> FrameEvaluator::joints(std::size_t part) const { return impl_->parts[part].joints; }

void FrameEvaluator::skin_welded(std::size_t part, bool dqs, Positions& out) {
  auto& s = impl_->parts[part];
  const CharacterPart& cp = impl_->character.parts[part];
  out.resize(cp.topology.vertex_count());
  const Positions& source = s.morphs_active ? s.morphed : cp.topology.rest;
  if (dqs) skin_dqs(source, cp.welded_influences, s.joints, out);
  else skin_lbs(source, cp.welded_influences, s.joints, out);
}

} // namespace volskin
