#define BOOST_TEST_MODULE corrector
#include <boost/test/unit_test.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <thread>

#include "support/procedural.hpp"
#include "volskin/corrector.hpp"
#include "volskin/error.hpp"

using namespace volskin;
using volskin::test::SurfaceMesh;

namespace {

using Center = std::array<double, 3>;

/// Reference cone volume of a face subset, long double accumulation (independent of the library).
double reference_volume(const Positions& p, const std::vector<Triangle>& tris, const std::vector<std::int32_t>& faces,
                        const Center& c) {
  long double sum = 0;
  for (std::int32_t f : faces) {
    const Triangle& t = tris[static_cast<std::size_t>(f)];
    long double q[3][3];
    for (int k = 0; k < 3; ++k) {
      const auto i = static_cast<std::size_t>(t[k]);
      q[k][0] = static_cast<long double>(p.x[i]) - c[0];
      q[k][1] = static_cast<long double>(p.y[i]) - c[1];
      q[k][2] = static_cast<long double>(p.z[i]) - c[2];
    }
    sum += q[0][0] * (q[1][1] * q[2][2] - q[1][2] * q[2][1]) + q[0][1] * (q[1][2] * q[2][0] - q[1][0] * q[2][2]) +
           q[0][2] * (q[1][0] * q[2][1] - q[1][1] * q[2][0]);
  }
  return static_cast<double>(sum / 6);
}

std::vector<std::int32_t> all_faces(const SurfaceMesh& m) {
  std::vector<std::int32_t> f(m.triangles.size());
  for (std::size_t i = 0; i < f.size(); ++i) f[i] = static_cast<std::int32_t>(i);
  return f;
}

Center face_centroid(const Positions& p, const std::vector<Triangle>& tris, const std::vector<std::int32_t>& faces) {
  Center c{0, 0, 0};
  for (std::int32_t f : faces)
    for (std::int32_t v : tris[static_cast<std::size_t>(f)]) {
      const auto i = static_cast<std::size_t>(v);
      c[0] += p.x[i];
      c[1] += p.y[i];
      c[2] += p.z[i];
    }
  for (double& v : c) v /= 3.0 * static_cast<double>(faces.size());
  return c;
}

/// A smooth random deformation: anisotropic scale, rotation, translation and a sinusoidal wobble.
struct Deformation {
  Eigen::Matrix3d linear;
  Eigen::Vector3d translation, wave_k, wave_a;
  double phase = 0;

  static Deformation random(std::mt19937& rng, double amount = 0.1) {
    std::uniform_real_distribution<double> u(-1, 1);
    Deformation d;
    const Eigen::Matrix3d rotation =
        Eigen::Quaterniond(Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
    const Eigen::Vector3d scale(1 + amount * u(rng), 1 + amount * u(rng), 1 + amount * u(rng));
    d.linear = rotation * scale.asDiagonal();
    d.translation = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 3.0;
    d.wave_k = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 4.0;
    d.wave_a = Eigen::Vector3d(u(rng), u(rng), u(rng)) * amount;
    d.phase = u(rng) * std::numbers::pi;
    return d;
  }
  Eigen::Vector3d operator()(const Eigen::Vector3d& p) const {
    return linear * (p + wave_a * std::sin(wave_k.dot(p) + phase)) + translation;
  }
  Positions apply(const Positions& p) const {
    Positions out;
    out.resize(p.size());
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Eigen::Vector3d q = (*this)(Eigen::Vector3d(p.x[i], p.y[i], p.z[i]));
      out.set(i, {q.x(), q.y(), q.z()});
    }
    return out;
  }
  Center apply(const Center& c) const {
    const Eigen::Vector3d q = linear * Eigen::Vector3d(c[0], c[1], c[2]) + translation;
    return {q.x(), q.y(), q.z()};
  }
};

std::vector<double> random_gamma(std::mt19937& rng, std::size_t n, double zero_fraction) {
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> gamma(n);
  for (double& g : gamma) g = u(rng) < zero_fraction ? 0.0 : 0.05 + 0.95 * u(rng);
  return gamma;
}

/// Splits the faces into `count` regions by slabs along a direction (by face centroid).
std::vector<RegionSpec> slab_regions(const SurfaceMesh& m, int count, const Eigen::Vector3d& dir) {
  std::vector<double> key(m.triangles.size());
  double lo = 1e300, hi = -1e300;
  for (std::size_t f = 0; f < key.size(); ++f) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (std::int32_t v : m.triangles[f]) c += Eigen::Vector3d(m.positions.x[v], m.positions.y[v], m.positions.z[v]);
    key[f] = dir.dot(c / 3);
    lo = std::min(lo, key[f]);
    hi = std::max(hi, key[f]);
  }
  std::vector<RegionSpec> regions(static_cast<std::size_t>(count));
  for (std::size_t f = 0; f < key.size(); ++f) {
    const int r = std::min(count - 1, static_cast<int>((key[f] - lo) / (hi - lo) * count));
    regions[static_cast<std::size_t>(r)].faces.push_back(static_cast<std::int32_t>(f));
  }
  return regions;
}

/// LBS-like bend of a y-axis cylinder at y = joint by `angle` about z, weights blended over ±width.
Positions bend(const Positions& rest, double joint, double width, double angle, std::vector<double>* gamma) {
  Positions out;
  out.resize(rest.size());
  if (gamma) gamma->resize(rest.size());
  const double c = std::cos(angle), s = std::sin(angle);
  for (std::size_t i = 0; i < rest.size(); ++i) {
    const double t = std::clamp((rest.y[i] - joint + width) / (2 * width), 0.0, 1.0);
    const double w = t * t * (3 - 2 * t);
    const double x = rest.x[i], y = rest.y[i] - joint;
    const double rx = c * x - s * y, ry = s * x + c * y + joint;
    out.set(i, {(1 - w) * rest.x[i] + w * rx, (1 - w) * rest.y[i] + w * ry, rest.z[i]});
    if (gamma) (*gamma)[i] = 1 - std::max(w, 1 - w);
  }
  return out;
}

struct Case {
  SurfaceMesh mesh;
  std::vector<RegionSpec> regions;
  std::vector<Center> rest_centers;
  std::vector<double> targets;
};

Case make_case(SurfaceMesh mesh, std::vector<RegionSpec> regions) {
  Case c;
  c.mesh = std::move(mesh);
  c.regions = std::move(regions);
  for (const RegionSpec& r : c.regions) {
    c.rest_centers.push_back(face_centroid(c.mesh.positions, c.mesh.triangles, r.faces));
    c.targets.push_back(reference_volume(c.mesh.positions, c.mesh.triangles, r.faces, c.rest_centers.back()));
  }
  return c;
}

double max_relative_error(const Case& c, const Positions& p, const std::vector<Center>& centers,
                          const std::vector<std::uint8_t>* skipped = nullptr) {
  double e = 0;
  for (std::size_t r = 0; r < c.regions.size(); ++r) {
    if (skipped && (*skipped)[r]) continue;
    e = std::max(e, std::abs(reference_volume(p, c.mesh.triangles, c.regions[r].faces, centers[r]) / c.targets[r] - 1));
  }
  return e;
}

/// Corrects `frames` random deformations of the case and checks every region's volume.
void check_random_frames(const Case& c, Method method, double bound, int frames, unsigned seed, double zero_fraction) {
  std::mt19937 rng(seed);
  const std::size_t n = c.mesh.positions.size();
  double worst = 0, worst_iterations = 0;
  for (int frame = 0; frame < frames; ++frame) {
    const std::vector<double> gamma = random_gamma(rng, n, zero_fraction);
    VolumeCorrector corrector(c.mesh.triangles, n, gamma, c.regions, {.method = method});
    auto scratch = corrector.make_scratch();
    const Deformation d = Deformation::random(rng);
    Positions p = d.apply(c.mesh.positions);
    const Positions before = p;
    std::vector<Center> centers;
    for (const Center& rc : c.rest_centers) centers.push_back(d.apply(rc));
    CorrectionResult result;
    corrector.correct(p, c.targets, centers, *scratch, result);
    BOOST_TEST_CONTEXT("frame " << frame) {
      BOOST_TEST((result.status == Status::ok));
      const double e0 = max_relative_error(c, before, centers);
      const double e1 = max_relative_error(c, p, centers);
      BOOST_TEST(e0 > 1e-3);  // the deformation really changed the volumes
      BOOST_TEST(e1 <= bound, "relative volume error " << e1 << " (before " << e0 << ")");
      worst = std::max(worst, e1);
      worst_iterations = std::max(worst_iterations, static_cast<double>(result.iterations));
      for (std::size_t r = 0; r < c.regions.size(); ++r) {
        const double ref = reference_volume(p, c.mesh.triangles, c.regions[r].faces, centers[r]);
        BOOST_TEST(std::abs(result.volume_after[r] - ref) <= 1e-12 * std::abs(ref));
        const double ref0 = reference_volume(before, c.mesh.triangles, c.regions[r].faces, centers[r]);
        BOOST_TEST(std::abs(result.volume_before[r] - ref0) <= 1e-12 * std::abs(ref0));
      }
      bool fixed = true, finite = true;
      for (std::size_t i = 0; i < n; ++i) {
        if (gamma[i] == 0 && !(p.x[i] == before.x[i] && p.y[i] == before.y[i] && p.z[i] == before.z[i]))
          fixed = false;
        finite = finite && std::isfinite(p.x[i]) && std::isfinite(p.y[i]) && std::isfinite(p.z[i]);
      }
      BOOST_TEST(fixed);
      BOOST_TEST(finite);
    }
  }
  BOOST_TEST_MESSAGE(to_string(method) << ", " << c.regions.size() << " regions, " << n << " vertices: max |V/V0 - 1| = "
                                       << worst << ", max iterations " << worst_iterations);
}

Case two_spheres() {
  SurfaceMesh a = volskin::test::icosphere(2, 1.0), b = volskin::test::icosphere(3, 0.6);
  SurfaceMesh m = a;
  const auto offset = static_cast<std::int32_t>(a.positions.size());
  m.positions.resize(a.positions.size() + b.positions.size());
  for (std::size_t i = 0; i < b.positions.size(); ++i)
    m.positions.set(i + a.positions.size(), {b.positions.x[i] + 2.5, b.positions.y[i], b.positions.z[i]});
  std::vector<RegionSpec> regions(2);
  for (std::size_t f = 0; f < a.triangles.size(); ++f) regions[0].faces.push_back(static_cast<std::int32_t>(f));
  for (const Triangle& t : b.triangles) {
    regions[1].faces.push_back(static_cast<std::int32_t>(m.triangles.size()));
    m.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
  }
  return make_case(std::move(m), std::move(regions));
}

} // namespace

BOOST_AUTO_TEST_CASE(axes_sphere_random_frames) {
  const SurfaceMesh sphere = volskin::test::icosphere(3, 1.0);
  const Case c = make_case(sphere, {RegionSpec{all_faces(sphere)}});
  check_random_frames(c, Method::axes, 1e-12, 20, 11, 0.3);
}

BOOST_AUTO_TEST_CASE(axes_cylinder_random_frames) {
  const SurfaceMesh cyl = volskin::test::cylinder(12, 20, 0.3, 2.0);
  const Case c = make_case(cyl, {RegionSpec{all_faces(cyl)}});
  check_random_frames(c, Method::axes, 1e-12, 20, 12, 0.2);
}

BOOST_AUTO_TEST_CASE(normal_sphere_and_cylinder_random_frames) {
  const SurfaceMesh sphere = volskin::test::icosphere(3, 1.0);
  check_random_frames(make_case(sphere, {RegionSpec{all_faces(sphere)}}), Method::normal, 1e-10, 20, 13, 0.3);
  const SurfaceMesh cyl = volskin::test::cylinder(12, 20, 0.3, 2.0);
  check_random_frames(make_case(cyl, {RegionSpec{all_faces(cyl)}}), Method::normal, 1e-10, 20, 14, 0.2);
}

BOOST_AUTO_TEST_CASE(independent_components_both_methods) {
  const Case c = two_spheres();
  check_random_frames(c, Method::axes, 1e-12, 10, 15, 0.3);
  check_random_frames(c, Method::normal, 1e-10, 10, 16, 0.3);
}

BOOST_AUTO_TEST_CASE(coupled_regions_both_methods) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int count = 3; count <= 5; ++count) {
    const Eigen::Vector3d dir = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const SurfaceMesh sphere = volskin::test::icosphere(3, 1.0);
    const Case cs = make_case(sphere, slab_regions(sphere, count, dir));
    check_random_frames(cs, Method::axes, 1e-10, 5, 100u + static_cast<unsigned>(count), 0.2);
    check_random_frames(cs, Method::normal, 1e-10, 5, 200u + static_cast<unsigned>(count), 0.2);
    const SurfaceMesh cyl = volskin::test::cylinder(16, 16, 0.3, 2.0);
    const Case cc = make_case(cyl, slab_regions(cyl, count, Eigen::Vector3d::UnitY()));
    check_random_frames(cc, Method::axes, 1e-10, 5, 300u + static_cast<unsigned>(count), 0.2);
    check_random_frames(cc, Method::normal, 1e-10, 5, 400u + static_cast<unsigned>(count), 0.2);
  }
}

BOOST_AUTO_TEST_CASE(bent_cylinder_with_weight_gamma) {
  const SurfaceMesh cyl = volskin::test::cylinder(24, 24, 0.25, 2.0);
  const Case c = make_case(cyl, {RegionSpec{all_faces(cyl)}});
  for (Method method : {Method::axes, Method::normal}) {
    for (double angle : {0.3, 0.8, 1.4, 2.0}) {
      std::vector<double> gamma;
      Positions p = bend(cyl.positions, 1.0, 0.3, angle, &gamma);
      const Positions before = p;
      VolumeCorrector corrector(cyl.triangles, p.size(), gamma, c.regions, {.method = method});
      auto scratch = corrector.make_scratch();
      const std::vector<Center> centers{face_centroid(p, cyl.triangles, c.regions[0].faces)};
      CorrectionResult result;
      corrector.correct(p, c.targets, centers, *scratch, result);
      BOOST_TEST_CONTEXT(to_string(method) << " angle " << angle) {
        BOOST_TEST(max_relative_error(c, before, centers) > 1e-3);
        BOOST_TEST(max_relative_error(c, p, centers) <= (method == Method::axes ? 1e-12 : 1e-10));
        BOOST_TEST((result.status == Status::ok));
        bool fixed = true;
        for (std::size_t i = 0; i < p.size(); ++i)
          if (gamma[i] == 0) fixed = fixed && p[i] == before[i];
        BOOST_TEST(fixed);
      }
    }
  }
}

BOOST_AUTO_TEST_CASE(gamma_zero_region_is_skipped) {
  const SurfaceMesh sphere = volskin::test::icosphere(3, 1.0);
  const Case c = make_case(sphere, slab_regions(sphere, 4, Eigen::Vector3d(0.3, 1, 0.2).normalized()));
  const std::size_t n = sphere.positions.size();
  std::mt19937 rng(21);
  for (Method method : {Method::axes, Method::normal}) {
    std::vector<double> gamma = random_gamma(rng, n, 0.1);
    for (std::int32_t f : c.regions[1].faces)
      for (std::int32_t v : sphere.triangles[static_cast<std::size_t>(f)]) gamma[static_cast<std::size_t>(v)] = 0;
    VolumeCorrector corrector(sphere.triangles, n, gamma, c.regions, {.method = method});
    auto scratch = corrector.make_scratch();
    const Deformation d = Deformation::random(rng);
    Positions p = d.apply(sphere.positions);
    const Positions before = p;
    std::vector<Center> centers;
    for (const Center& rc : c.rest_centers) centers.push_back(d.apply(rc));
    CorrectionResult result;
    Positions u;
    corrector.correct(p, c.targets, centers, *scratch, result, &u);
    BOOST_TEST((result.status == Status::gamma_zero));
    BOOST_TEST(result.skipped == std::vector<std::uint8_t>({0, 1, 0, 0}), boost::test_tools::per_element());
    BOOST_TEST(max_relative_error(c, p, centers, &result.skipped) <= 1e-10);
    BOOST_TEST(result.volume_after[1] == result.volume_before[1]);
    bool fixed = true, finite = true;
    for (std::size_t i = 0; i < n; ++i) {
      if (gamma[i] == 0) fixed = fixed && p[i] == before[i] && u[i] == std::array<double, 3>{0, 0, 0};
      finite = finite && std::isfinite(p.x[i] + p.y[i] + p.z[i]);
    }
    BOOST_TEST(fixed);
    BOOST_TEST(finite);
    for (double v : result.volume_after) BOOST_TEST(std::isfinite(v));
  }
}

BOOST_AUTO_TEST_CASE(gamma_zero_everywhere_moves_nothing) {
  const SurfaceMesh sphere = volskin::test::icosphere(2, 1.0);
  const Case c = make_case(sphere, {RegionSpec{all_faces(sphere)}});
  std::mt19937 rng(22);
  for (Method method : {Method::axes, Method::normal, Method::none}) {
    const std::vector<double> gamma(sphere.positions.size(), 0.0);
    VolumeCorrector corrector(sphere.triangles, gamma.size(), gamma, c.regions, {.method = method});
    auto scratch = corrector.make_scratch();
    const Deformation d = Deformation::random(rng);
    Positions p = d.apply(sphere.positions);
    const Positions before = p;
    CorrectionResult result;
    const std::vector<Center> centers{d.apply(c.rest_centers[0])};
    corrector.correct(p, c.targets, centers, *scratch, result);
    BOOST_TEST((p == before));
    BOOST_TEST(result.skipped[0] == 1);
    BOOST_TEST((result.status == (method == Method::none ? Status::ok : Status::gamma_zero)));
    BOOST_TEST(result.max_displacement == 0.0);
    BOOST_TEST(std::isfinite(result.volume_after[0]));
  }
}

BOOST_AUTO_TEST_CASE(method_none_moves_nothing_and_reports_volumes) {
  const SurfaceMesh sphere = volskin::test::icosphere(3, 1.0);
  const Case c = make_case(sphere, slab_regions(sphere, 3, Eigen::Vector3d::UnitX()));
  std::mt19937 rng(23);
  const std::vector<double> gamma = random_gamma(rng, sphere.positions.size(), 0.0);
  VolumeCorrector corrector(sphere.triangles, gamma.size(), gamma, c.regions, {.method = Method::none});
  auto scratch = corrector.make_scratch();
  const Deformation d = Deformation::random(rng);
  Positions p = d.apply(sphere.positions);
  const Positions before = p;
  std::vector<Center> centers;
  for (const Center& rc : c.rest_centers) centers.push_back(d.apply(rc));
  CorrectionResult result;
  corrector.correct(p, c.targets, centers, *scratch, result);
  BOOST_TEST((p == before));
  const std::vector<double> reference = corrector.region_volumes(p, centers);
  for (std::size_t r = 0; r < 3; ++r) {
    const double ref = reference_volume(p, sphere.triangles, c.regions[r].faces, centers[r]);
    BOOST_TEST(std::abs(result.volume_after[r] - ref) <= 1e-13 * std::abs(ref));
    BOOST_TEST(std::abs(reference[r] - ref) <= 1e-14 * std::abs(ref));
  }
}

// Each axis step moves only its own coordinate, so the returned displacement holds the three steps;
// each must be the minimal Σ u²/γ solution of its linear constraints, here from a dense KKT solve with
// finite-difference gradients (exact: V is linear in each coordinate).
BOOST_AUTO_TEST_CASE(axes_steps_are_minimum_gamma_norm_kkt_solutions) {
  const SurfaceMesh sphere = volskin::test::icosphere(1, 1.0);
  const std::size_t n = sphere.positions.size();
  std::mt19937 rng(31);
  for (int count : {1, 3}) {
    const Case c = count == 1 ? make_case(sphere, {RegionSpec{all_faces(sphere)}})
                              : make_case(sphere, slab_regions(sphere, count, Eigen::Vector3d(1, 0.4, 0.2).normalized()));
    const std::size_t R = c.regions.size();
    for (int repeat = 0; repeat < 5; ++repeat) {
      const std::vector<double> gamma = random_gamma(rng, n, 0.25);
      VolumeCorrector corrector(sphere.triangles, n, gamma, c.regions);
      auto scratch = corrector.make_scratch();
      const Deformation d = Deformation::random(rng, 0.15);
      Positions p = d.apply(sphere.positions);
      Positions step = p;
      std::vector<Center> centers;
      for (const Center& rc : c.rest_centers) centers.push_back(d.apply(rc));
      CorrectionResult result;
      Positions u;
      corrector.correct(p, c.targets, centers, *scratch, result, &u);

      std::vector<std::size_t> free;
      for (std::size_t i = 0; i < n; ++i)
        if (gamma[i] > 0) free.push_back(i);
      const auto F = static_cast<Eigen::Index>(free.size()), Ri = static_cast<Eigen::Index>(R);
      for (int axis = 0; axis < 3; ++axis) {
        std::vector<double>& coord = axis == 0 ? step.x : axis == 1 ? step.y : step.z;
        const std::vector<double>& applied = axis == 0 ? u.x : axis == 1 ? u.y : u.z;
        Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(F + Ri, F + Ri);
        Eigen::VectorXd rhs = Eigen::VectorXd::Zero(F + Ri);
        for (Eigen::Index a = 0; a < F; ++a) kkt(a, a) = 1 / gamma[free[static_cast<std::size_t>(a)]];
        for (std::size_t r = 0; r < R; ++r) {
          const double v = reference_volume(step, sphere.triangles, c.regions[r].faces, centers[r]);
          rhs[F + static_cast<Eigen::Index>(r)] = (c.targets[r] - v) / (3 - axis);
          for (Eigen::Index a = 0; a < F; ++a) {
            const std::size_t i = free[static_cast<std::size_t>(a)];
            const double h = 1e-3, keep = coord[i];
            coord[i] = keep + h;
            const double vp = reference_volume(step, sphere.triangles, c.regions[r].faces, centers[r]);
            coord[i] = keep - h;
            const double vm = reference_volume(step, sphere.triangles, c.regions[r].faces, centers[r]);
            coord[i] = keep;
            const double grad = (vp - vm) / (2 * h);
            kkt(F + static_cast<Eigen::Index>(r), a) = grad;
            kkt(a, F + static_cast<Eigen::Index>(r)) = grad;
          }
        }
        const Eigen::VectorXd solution = kkt.fullPivLu().solve(rhs);
        double max_diff = 0, max_u = 0;
        for (Eigen::Index a = 0; a < F; ++a) {
          const std::size_t i = free[static_cast<std::size_t>(a)];
          max_diff = std::max(max_diff, std::abs(solution[a] - applied[i]));
          max_u = std::max(max_u, std::abs(applied[i]));
        }
        BOOST_TEST_CONTEXT("regions " << count << " repeat " << repeat << " axis " << axis) {
          BOOST_TEST(max_u > 1e-4);
          BOOST_TEST(max_diff <= 1e-9, "max |u − u_kkt| = " << max_diff);
        }
        for (std::size_t i = 0; i < n; ++i) coord[i] += applied[i];
      }
    }
  }
}

BOOST_AUTO_TEST_CASE(correct_volume_needs_no_correction) {
  const SurfaceMesh sphere = volskin::test::icosphere(3, 1.0);
  std::mt19937 rng(41);
  for (int count : {1, 3})
    for (Method method : {Method::axes, Method::normal}) {
      const Case c = count == 1 ? make_case(sphere, {RegionSpec{all_faces(sphere)}})
                                : make_case(sphere, slab_regions(sphere, count, Eigen::Vector3d::UnitZ()));
      const std::vector<double> gamma = random_gamma(rng, sphere.positions.size(), 0.2);
      VolumeCorrector corrector(sphere.triangles, gamma.size(), gamma, c.regions, {.method = method});
      auto scratch = corrector.make_scratch();
      CorrectionResult result;
      // At rest: nothing to do.
      Positions p = sphere.positions;
      corrector.correct(p, c.targets, c.rest_centers, *scratch, result);
      BOOST_TEST(result.max_displacement <= 1e-13);
      // Rigidly moved (rotation + translation), centres moved along: stays put.
      Deformation rigid = Deformation::random(rng, 0.0);
      rigid.wave_a.setZero();
      p = rigid.apply(sphere.positions);
      const Positions moved = p;
      std::vector<Center> centers;
      for (const Center& rc : c.rest_centers) centers.push_back(rigid.apply(rc));
      corrector.correct(p, c.targets, centers, *scratch, result);
      BOOST_TEST(result.max_displacement <= 1e-12);
      double max_move = 0;
      for (std::size_t i = 0; i < p.size(); ++i)
        max_move = std::max({max_move, std::abs(p.x[i] - moved.x[i]), std::abs(p.y[i] - moved.y[i]),
                             std::abs(p.z[i] - moved.z[i])});
      BOOST_TEST(max_move <= 1e-12);
    }
}

BOOST_AUTO_TEST_CASE(normal_method_moves_along_input_normals) {
  const SurfaceMesh sphere = volskin::test::icosphere(3, 1.0);
  const Case c = make_case(sphere, {RegionSpec{all_faces(sphere)}});
  std::mt19937 rng(51);
  const std::vector<double> gamma = random_gamma(rng, sphere.positions.size(), 0.2);
  VolumeCorrector corrector(sphere.triangles, gamma.size(), gamma, c.regions, {.method = Method::normal});
  auto scratch = corrector.make_scratch();
  const Deformation d = Deformation::random(rng);
  Positions p = d.apply(sphere.positions);
  const Positions before = p;
  // Area-weighted vertex normals of the input frame.
  std::vector<Eigen::Vector3d> normal(p.size(), Eigen::Vector3d::Zero());
  for (const Triangle& t : sphere.triangles) {
    const Eigen::Vector3d a(p.x[t[0]], p.y[t[0]], p.z[t[0]]), b(p.x[t[1]], p.y[t[1]], p.z[t[1]]),
        cc(p.x[t[2]], p.y[t[2]], p.z[t[2]]);
    const Eigen::Vector3d area = (b - a).cross(cc - a);
    for (std::int32_t v : t) normal[static_cast<std::size_t>(v)] += area;
  }
  CorrectionResult result;
  Positions u;
  const std::vector<Center> centers{d.apply(c.rest_centers[0])};
  corrector.correct(p, c.targets, centers, *scratch, result, &u);
  BOOST_TEST(result.max_displacement > 1e-3);
  double worst = 0, max_len = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector3d ui(u.x[i], u.y[i], u.z[i]);
    worst = std::max(worst, ui.cross(normal[i].normalized()).norm());
    max_len = std::max(max_len, ui.norm());
    const Eigen::Vector3d moved(p.x[i] - before.x[i], p.y[i] - before.y[i], p.z[i] - before.z[i]);
    BOOST_TEST((moved - ui).norm() <= 1e-14);
  }
  BOOST_TEST(worst <= 1e-12 * max_len);
  BOOST_TEST(std::abs(max_len - result.max_displacement) <= 1e-15);
}

BOOST_AUTO_TEST_CASE(threads_with_own_scratch_match_serial_bit_for_bit) {
  const SurfaceMesh sphere = volskin::test::icosphere(3, 1.0);
  std::mt19937 rng(61);
  for (int count : {1, 4})
    for (Method method : {Method::axes, Method::normal}) {
      const Case c = count == 1 ? make_case(sphere, {RegionSpec{all_faces(sphere)}})
                                : make_case(sphere, slab_regions(sphere, count, Eigen::Vector3d::UnitY()));
      const std::vector<double> gamma = random_gamma(rng, sphere.positions.size(), 0.2);
      const VolumeCorrector corrector(sphere.triangles, gamma.size(), gamma, c.regions, {.method = method});
      constexpr int frames = 16;
      std::vector<Positions> input(frames);
      std::vector<std::vector<Center>> centers(frames);
      for (int f = 0; f < frames; ++f) {
        const Deformation d = Deformation::random(rng);
        input[f] = d.apply(sphere.positions);
        for (const Center& rc : c.rest_centers) centers[f].push_back(d.apply(rc));
      }
      std::vector<Positions> serial = input, parallel = input;
      std::vector<CorrectionResult> serial_result(frames), parallel_result(frames);
      auto scratch = corrector.make_scratch();
      for (int f = 0; f < frames; ++f) corrector.correct(serial[f], c.targets, centers[f], *scratch, serial_result[f]);
      std::vector<std::thread> threads;
      for (int t = 0; t < 4; ++t)
        threads.emplace_back([&, t] {
          auto own = corrector.make_scratch();
          for (int f = t; f < frames; f += 4) corrector.correct(parallel[f], c.targets, centers[f], *own, parallel_result[f]);
        });
      for (auto& t : threads) t.join();
      for (int f = 0; f < frames; ++f) {
        BOOST_TEST((serial[f] == parallel[f]));
        BOOST_TEST(serial_result[f].volume_after == parallel_result[f].volume_after);
        BOOST_TEST(serial_result[f].max_displacement == parallel_result[f].max_displacement);
      }
    }
}

BOOST_AUTO_TEST_CASE(scratch_is_reusable_across_frames) {
  // Same frame corrected after an unrelated frame with the same scratch gives the same answer.
  const SurfaceMesh sphere = volskin::test::icosphere(2, 1.0);
  const Case c = make_case(sphere, slab_regions(sphere, 3, Eigen::Vector3d::UnitX()));
  std::mt19937 rng(71);
  const std::vector<double> gamma = random_gamma(rng, sphere.positions.size(), 0.2);
  for (Method method : {Method::axes, Method::normal}) {
    const VolumeCorrector corrector(sphere.triangles, gamma.size(), gamma, c.regions, {.method = method});
    const Deformation d1 = Deformation::random(rng), d2 = Deformation::random(rng);
    std::vector<Center> c1, c2;
    for (const Center& rc : c.rest_centers) {
      c1.push_back(d1.apply(rc));
      c2.push_back(d2.apply(rc));
    }
    auto fresh = corrector.make_scratch(), reused = corrector.make_scratch();
    CorrectionResult r1, r2;
    Positions a = d1.apply(sphere.positions), b = d2.apply(sphere.positions), a2 = a;
    Positions ua, ua2;
    corrector.correct(a, c.targets, c1, *fresh, r1, &ua);
    corrector.correct(b, c.targets, c2, *reused, r2);
    corrector.correct(a2, c.targets, c1, *reused, r2, &ua2);
    BOOST_TEST((a == a2));
    BOOST_TEST((ua == ua2));
  }
}

BOOST_AUTO_TEST_CASE(method_names) {
  for (Method m : {Method::none, Method::axes, Method::normal}) BOOST_TEST((parse_method(to_string(m)) == m));
  BOOST_CHECK_THROW(parse_method("rubber"), OptionError);
  BOOST_TEST(to_string(Status::gamma_zero) == "gamma_zero");
}
