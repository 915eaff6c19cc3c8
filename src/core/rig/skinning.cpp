#include "volskin/core/rig/skinning.hpp"

#include <Eigen/Geometry>
#include <cassert>
#include <cmath>

namespace volskin {

namespace {

template <int Width>
void lbs_kernel(std::size_t n, int runtime_width, const double* __restrict rx, const double* __restrict ry,
                const double* __restrict rz, const std::int32_t* __restrict joint,
                const double* __restrict weight, const double* __restrict joints, double* __restrict ox,
                double* __restrict oy, double* __restrict oz) {
  const std::size_t width = Width > 0 ? static_cast<std::size_t>(Width) : static_cast<std::size_t>(runtime_width);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t* ji = joint + i * width;
    const double* wi = weight + i * width;
    double m[12] = {};
    for (std::size_t s = 0; s < width; ++s) {
      const double w = wi[s];
      if (w == 0.0) continue;
      const double* a = joints + 12 * static_cast<std::size_t>(ji[s]);
      for (int k = 0; k < 12; ++k) m[k] += w * a[k];
    }
    const double x = rx[i], y = ry[i], z = rz[i];
    ox[i] = m[0] * x + m[1] * y + m[2] * z + m[3];
    oy[i] = m[4] * x + m[5] * y + m[6] * z + m[7];
    oz[i] = m[8] * x + m[9] * y + m[10] * z + m[11];
  }
}

/// A joint matrix split as M = [R | t] · [P | 0]: the rigid part as a unit dual quaternion
/// (real q = x,y,z,w; dual d = ½ (t,0) q) and the residual linear part P = Rᵀ L.
struct DualJoint {
  double q[8];   ///< real part x,y,z,w then dual part x,y,z,w
  double p[12];  ///< row-major 3×3 residual, padded to 12 for vector loads
  bool residual;
};

/// R is the rotation nearest the column-normalised linear part (exact for L = R·diag(s), the TRS
/// case); any rotation makes M = [R | t] · [P | 0] an exact factorisation.
DualJoint dual_joint(const Affine& a) {
  Eigen::Matrix3d l;
  l << a[0], a[1], a[2], a[4], a[5], a[6], a[8], a[9], a[10];
  Eigen::Matrix3d c = l;
  for (int k = 0; k < 3; ++k) {
    const double n = c.col(k).norm();
    if (n > 0) c.col(k) /= n;
  }
  if (c.determinant() < 0) c.col(0) = -c.col(0);
  Eigen::Quaterniond q(c);
  q.normalize();
  DualJoint dj{};
  dj.q[0] = q.x(); dj.q[1] = q.y(); dj.q[2] = q.z(); dj.q[3] = q.w();
  const double tx = a[3], ty = a[7], tz = a[11];
  // d = ½ (t, 0) ⊗ q
  dj.q[4 + 0] = 0.5 * (tx * q.w() + ty * q.z() - tz * q.y());
  dj.q[4 + 1] = 0.5 * (-tx * q.z() + ty * q.w() + tz * q.x());
  dj.q[4 + 2] = 0.5 * (tx * q.y() - ty * q.x() + tz * q.w());
  dj.q[4 + 3] = -0.5 * (tx * q.x() + ty * q.y() + tz * q.z());
  const Eigen::Matrix3d p = q.toRotationMatrix().transpose() * l;
  dj.residual = (p - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-14;
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) dj.p[3 * row + col] = dj.residual ? p(row, col) : (row == col ? 1.0 : 0.0);
  return dj;
}

} // namespace

void apply_morph_targets(const Positions& rest, std::span<const Positions> targets,
                         std::span<const double> weights, Positions& out) {
  const std::size_t n = rest.size();
  out.resize(n);
  std::copy(rest.x.begin(), rest.x.end(), out.x.begin());
  std::copy(rest.y.begin(), rest.y.end(), out.y.begin());
  std::copy(rest.z.begin(), rest.z.end(), out.z.begin());
  const std::size_t count = std::min(targets.size(), weights.size());
  for (std::size_t t = 0; t < count; ++t) {
    const double w = weights[t];
    if (w == 0.0) continue;
    const Positions& d = targets[t];
    assert(d.size() == n);
    for (std::size_t i = 0; i < n; ++i) {
      out.x[i] += w * d.x[i];
      out.y[i] += w * d.y[i];
      out.z[i] += w * d.z[i];
    }
  }
}

void skin_lbs(const Positions& rest, const Influences& influences, std::span<const Affine> joints,
              Positions& out) {
  const std::size_t n = rest.size();
  assert(out.size() == n && influences.size() == n);
  const double* j = joints.empty() ? nullptr : joints.front().data();
  const auto* ji = influences.joint.data();
  const auto* wi = influences.weight.data();
  switch (influences.width) {
    case 4:
      lbs_kernel<4>(n, 4, rest.x.data(), rest.y.data(), rest.z.data(), ji, wi, j, out.x.data(), out.y.data(),
                    out.z.data());
      break;
    case 8:
      lbs_kernel<8>(n, 8, rest.x.data(), rest.y.data(), rest.z.data(), ji, wi, j, out.x.data(), out.y.data(),
                    out.z.data());
      break;
    default:
      lbs_kernel<0>(n, influences.width, rest.x.data(), rest.y.data(), rest.z.data(), ji, wi, j, out.x.data(),
                    out.y.data(), out.z.data());
  }
}

void skin_dqs(const Positions& rest, const Influences& influences, std::span<const Affine> joints,
              Positions& out) {
  const std::size_t n = rest.size();
  assert(out.size() == n && influences.size() == n);
  thread_local std::vector<DualJoint> dual;
  dual.resize(joints.size());
  bool any_residual = false;
  for (std::size_t k = 0; k < joints.size(); ++k) {
    dual[k] = dual_joint(joints[k]);
    any_residual = any_residual || dual[k].residual;
  }
  const DualJoint* dual_joints = dual.data();
  const auto width = static_cast<std::size_t>(influences.width);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t* ji = influences.joint.data() + i * width;
    const double* wi = influences.weight.data() + i * width;
    std::size_t pivot = 0;
    for (std::size_t s = 1; s < width; ++s)
      if (wi[s] > wi[pivot]) pivot = s;
    const double* qp = dual_joints[ji[pivot]].q;
    double be[8] = {}, p[12] = {};
    for (std::size_t s = 0; s < width; ++s) {
      const double w = wi[s];
      if (w == 0.0) continue;
      const DualJoint& dj = dual_joints[ji[s]];
      if (any_residual)
        for (int k = 0; k < 12; ++k) p[k] += w * dj.p[k];
      const double dot = dj.q[0] * qp[0] + dj.q[1] * qp[1] + dj.q[2] * qp[2] + dj.q[3] * qp[3];
      const double sw = std::copysign(w, dot);
      for (int k = 0; k < 8; ++k) be[k] += sw * dj.q[k];
    }
    const double* b = be;
    const double* e = be + 4;
    double x = rest.x[i], y = rest.y[i], z = rest.z[i];
    if (any_residual) {
      const double sx = p[0] * x + p[1] * y + p[2] * z;
      const double sy = p[3] * x + p[4] * y + p[5] * z;
      const double sz = p[6] * x + p[7] * y + p[8] * z;
      x = sx; y = sy; z = sz;
    }
    const double norm = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2] + b[3] * b[3]);
    if (!(norm > 0)) {
      out.x[i] = x; out.y[i] = y; out.z[i] = z;
      continue;
    }
    const double inv = 1.0 / norm;
    const double qx = b[0] * inv, qy = b[1] * inv, qz = b[2] * inv, qw = b[3] * inv;
    const double ex = e[0] * inv, ey = e[1] * inv, ez = e[2] * inv, ew = e[3] * inv;
    // p' = p + 2 q⃗ × (q⃗ × p + w p) + 2 (w e⃗ − e_w q⃗ + q⃗ × e⃗)
    const double cx = qy * z - qz * y + qw * x;
    const double cy = qz * x - qx * z + qw * y;
    const double cz = qx * y - qy * x + qw * z;
    const double tx = 2 * (qw * ex - ew * qx + qy * ez - qz * ey);
    const double ty = 2 * (qw * ey - ew * qy + qz * ex - qx * ez);
    const double tz = 2 * (qw * ez - ew * qz + qx * ey - qy * ex);
    out.x[i] = x + 2 * (qy * cz - qz * cy) + tx;
    out.y[i] = y + 2 * (qz * cx - qx * cz) + ty;
    out.z[i] = z + 2 * (qx * cy - qy * cx) + tz;
  }
}

void blended_linear(const Influences& influences, std::span<const Affine> joints, std::vector<double>& out) {
  const std::size_t n = influences.size();
  const auto width = static_cast<std::size_t>(influences.width);
  out.assign(9 * n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    double* a = out.data() + 9 * i;
    for (std::size_t s = 0; s < width; ++s) {
      const double w = influences.weight[i * width + s];
      if (w == 0.0) continue;
      const Affine& m = joints[static_cast<std::size_t>(influences.joint[i * width + s])];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) a[3 * r + c] += w * m[static_cast<std::size_t>(4 * r + c)];
    }
  }
}

} // namespace volskin
