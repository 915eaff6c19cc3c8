#include "support/procedural.hpp"

#include <cmath>
#include <map>
#include <numbers>
#include <utility>

#include "volskin/synth/synth.hpp"

namespace volskin::test {

namespace {
void push(Positions& p, double x, double y, double z) {
  p.x.push_back(x); p.y.push_back(y); p.z.push_back(z);
}
} // namespace

SurfaceMesh unit_cube() {
  SurfaceMesh m;
  for (int i = 0; i < 8; ++i) push(m.positions, i & 1, (i >> 1) & 1, (i >> 2) & 1);
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

SurfaceMesh cylinder(int rings, int segments, double radius, double length) {
  ClosedSurface c = capped_cylinder(rings, segments, radius, length);
  return {std::move(c.positions), std::move(c.triangles)};
}

SurfaceMesh joined(const SurfaceMesh& a, const SurfaceMesh& b, double dx, double dy, double dz) {
  SurfaceMesh out = a;
  const auto base = static_cast<std::int32_t>(a.positions.size());
  for (std::size_t i = 0; i < b.positions.size(); ++i) {
    out.positions.x.push_back(b.positions.x[i] + dx);
    out.positions.y.push_back(b.positions.y[i] + dy);
    out.positions.z.push_back(b.positions.z[i] + dz);
  }
  for (auto t : b.triangles) out.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  return out;
}

SurfaceMesh icosphere(int subdivisions, double radius) {
  SurfaceMesh m;
  const double t = (1 + std::sqrt(5.0)) / 2;
  const double v[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                           {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  auto add = [&](double x, double y, double z) {
    const double n = std::sqrt(x * x + y * y + z * z);
    push(m.positions, radius * x / n, radius * y / n, radius * z / n);
    return static_cast<std::int32_t>(m.positions.size() - 1);
  };
  for (auto& p : v) add(p[0], p[1], p[2]);
  m.triangles = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                 {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (int level = 0; level < subdivisions; ++level) {
    std::map<std::pair<int, int>, std::int32_t> mid;
    auto midpoint = [&](std::int32_t a, std::int32_t b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      const auto i = add(m.positions.x[a] + m.positions.x[b], m.positions.y[a] + m.positions.y[b],
                         m.positions.z[a] + m.positions.z[b]);
      mid.emplace(key, i);
      return i;
    };
    std::vector<Triangle> next;
    for (auto [a, b, c] : m.triangles) {
      const auto ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      next.insert(next.end(), {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}});
    }
    m.triangles = std::move(next);
  }
  return m;
}

Asset two_bone_limb(int rings, int segments, double bend_radians, double blend_from, double blend_to) {
  const double length = 2.0;
  SurfaceMesh cyl = cylinder(rings, segments, 0.25, length);
  Asset asset;
  asset.path = "two_bone_limb";
  Mesh mesh;
  mesh.name = "limb";
  mesh.positions = cyl.positions;
  mesh.triangles = cyl.triangles;
  mesh.primitives.push_back({0, 0, cyl.positions.size(), 0, cyl.triangles.size()});
  mesh.influences.width = 4;
  for (std::size_t i = 0; i < cyl.positions.size(); ++i) {
    const double y = cyl.positions.y[i] / length;           // 0 … 1
    const double w = std::clamp((y - blend_from) / (blend_to - blend_from), 0.0, 1.0);
    const double s = w * w * (3 - 2 * w);
    mesh.influences.joint.insert(mesh.influences.joint.end(), {0, 1, 0, 0});
    mesh.influences.weight.insert(mesh.influences.weight.end(), {1 - s, s, 0, 0});
  }
  asset.meshes.push_back(std::move(mesh));

  Node body; body.name = "limb"; body.mesh = 0; body.skin = 0;
  Node upper; upper.name = "upper"; upper.children = {2};
  Node lower; lower.name = "lower"; lower.parent = 1; lower.translation = {0, length / 2, 0};
  asset.nodes = {body, upper, lower};
  asset.roots = {0, 1};

  Skin skin; skin.name = "limb_skin"; skin.joints = {1, 2}; skin.skeleton = 1;
  Eigen::Matrix4d ibm_lower = Eigen::Matrix4d::Identity();
  ibm_lower(1, 3) = -length / 2;
  skin.inverse_bind = {Eigen::Matrix4d::Identity(), ibm_lower};
  asset.skins.push_back(skin);

  Clip clip; clip.name = "bend";
  Channel rot; rot.node = 2; rot.path = ChannelPath::rotation; rot.components = 4;
  rot.times = {0.0, 0.5, 1.0};
  for (double f : {0.0, 0.5, 1.0}) {
    Eigen::Quaterniond q(Eigen::AngleAxisd(f * bend_radians, Eigen::Vector3d::UnitZ()));
    rot.values.insert(rot.values.end(), {q.x(), q.y(), q.z(), q.w()});
  }
  clip.channels.push_back(rot);
  clip.start = 0.0; clip.end = 1.0;
  asset.clips.push_back(clip);
  return asset;
}

long double reference_volume(const Positions& p, const std::vector<Triangle>& triangles) {
  long double sum = 0;
  for (const Triangle& t : triangles) {
    long double q[3][3];
    for (int k = 0; k < 3; ++k) {
      const auto i = static_cast<std::size_t>(t[k]);
      q[k][0] = p.x[i], q[k][1] = p.y[i], q[k][2] = p.z[i];
    }
    sum += q[0][0] * (q[1][1] * q[2][2] - q[1][2] * q[2][1]) + q[0][1] * (q[1][2] * q[2][0] - q[1][0] * q[2][2]) +
           q[0][2] * (q[1][0] * q[2][1] - q[1][1] * q[2][0]);
  }
  return sum / 6;
}

} // namespace volskin::test
