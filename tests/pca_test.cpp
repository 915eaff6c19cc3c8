#define BOOST_TEST_MODULE pca
#include <boost/test/unit_test.hpp>

#include <Eigen/SVD>
#include <cmath>
#include <random>

#include "volskin/pipeline/morph_targets.hpp"
#include "volskin/core/parallel.hpp"
#include "volskin/pipeline/pca.hpp"

using namespace volskin;

namespace {

Positions random_field(std::size_t n, std::mt19937& rng, double amplitude = 1.0) {
  std::normal_distribution<double> normal(0.0, amplitude);
  Positions p;
  p.resize(n);
  for (std::size_t i = 0; i < n; ++i) p.set(i, {normal(rng), normal(rng), normal(rng)});
  return p;
}

/// frames[f] = Σ_r a_fr · fields[r] with random coefficients.
std::vector<Positions> combine(const std::vector<Positions>& fields, std::size_t frame_count,
                               std::mt19937& rng, const std::vector<double>& amplitudes) {
  std::normal_distribution<double> normal(0.0, 1.0);
  const std::size_t n = fields.front().size();
  std::vector<Positions> frames(frame_count);
  for (auto& frame : frames) {
    frame.assign(n, 0.0);
    for (std::size_t r = 0; r < fields.size(); ++r) {
      const double a = amplitudes[r] * normal(rng);
      for (std::size_t i = 0; i < n; ++i) {
        frame.x[i] += a * fields[r].x[i];
        frame.y[i] += a * fields[r].y[i];
        frame.z[i] += a * fields[r].z[i];
      }
    }
  }
  return frames;
}

/// Max vertex distance between every frame and its reconstruction, computed independently.
double reconstruction_error(const std::vector<Positions>& frames, const PcaResult& pca) {
  double worst = 0.0;
  for (std::size_t f = 0; f < frames.size(); ++f)
    for (std::size_t i = 0; i < frames[f].size(); ++i) {
      double r[3] = {frames[f].x[i], frames[f].y[i], frames[f].z[i]};
      for (std::size_t k = 0; k < pca.basis.size(); ++k) {
        const double c = pca.coefficients[f][k];
        r[0] -= c * pca.basis[k].x[i];
        r[1] -= c * pca.basis[k].y[i];
        r[2] -= c * pca.basis[k].z[i];
      }
      worst = std::max(worst, std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
    }
  return worst;
}

/// Max vertex error of the best unweighted k-dimensional basis (leading left singular vectors of
/// the frames, computed independently of compress_frames).
double unweighted_error(const std::vector<Positions>& frames, std::size_t k) {
  const std::size_t n = frames.front().size();
  Eigen::MatrixXd d(static_cast<Eigen::Index>(3 * n), static_cast<Eigen::Index>(frames.size()));
  for (std::size_t f = 0; f < frames.size(); ++f)
    for (std::size_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c) d(static_cast<Eigen::Index>(3 * i + c), static_cast<Eigen::Index>(f)) = frames[f][i][static_cast<std::size_t>(c)];
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(d, Eigen::ComputeThinU);
  const Eigen::MatrixXd u = svd.matrixU().leftCols(static_cast<Eigen::Index>(k));
  const Eigen::MatrixXd residual = d - u * (u.transpose() * d);
  double worst = 0.0;
  for (Eigen::Index f = 0; f < residual.cols(); ++f)
    for (Eigen::Index r = 0; r < residual.rows(); r += 3) worst = std::max(worst, residual.col(f).segment(r, 3).norm());
  return worst;
}

double dot(const Positions& a, const Positions& b) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) s += a.x[i] * b.x[i] + a.y[i] * b.y[i] + a.z[i] * b.z[i];
  return s;
}

} // namespace

BOOST_AUTO_TEST_CASE(exact_low_rank_input_is_recovered_with_k_equal_to_rank) {
  std::mt19937 rng(1234);
  for (int repeat = 0; repeat < 5; ++repeat) {
    const std::size_t rank = 1 + static_cast<std::size_t>(repeat);
    std::vector<Positions> fields;
    for (std::size_t r = 0; r < rank; ++r) fields.push_back(random_field(300, rng));
    const auto frames = combine(fields, 60, rng, std::vector<double>(rank, 1.0));
    const auto pca = compress_frames(frames, {.tolerance = 1e-9, .scale = 1.0, .max_components = 32});
    BOOST_TEST(pca.basis.size() == rank);
    BOOST_TEST(pca.met_tolerance);
    BOOST_TEST(pca.max_error <= 1e-9);
    BOOST_TEST(reconstruction_error(frames, pca) <= 1e-9);
    for (std::size_t a = 0; a < pca.basis.size(); ++a)
      for (std::size_t b = 0; b < pca.basis.size(); ++b)
        BOOST_TEST(std::abs(dot(pca.basis[a], pca.basis[b]) - (a == b ? 1.0 : 0.0)) < 1e-12);
  }
}

BOOST_AUTO_TEST_CASE(tolerance_is_respected_with_the_smallest_k) {
  std::mt19937 rng(99);
  std::vector<Positions> fields;
  std::vector<double> amplitudes;
  for (int r = 0; r < 12; ++r) {
    fields.push_back(random_field(250, rng));
    amplitudes.push_back(std::pow(0.3, r));
  }
  const auto frames = combine(fields, 80, rng, amplitudes);
  for (const double tolerance : {1e-1, 1e-2, 1e-3, 1e-5}) {
    const PcaOptions options{.tolerance = tolerance, .scale = 2.0, .max_components = 32};
    const auto pca = compress_frames(frames, options);
    BOOST_TEST_INFO("tolerance " << tolerance << ", K = " << pca.basis.size());
    BOOST_TEST(pca.met_tolerance);
    BOOST_TEST(pca.basis.size() > 0u);
    BOOST_TEST(pca.basis.size() <= fields.size());
    const double error = reconstruction_error(frames, pca);
    BOOST_TEST(error <= tolerance * options.scale);
    BOOST_TEST(std::abs(error - pca.max_error) <= 1e-9 * (1 + error));
    // K is the smallest for the unweighted basis; with one fewer the cap binds and the reweighted
    // basis is tried: whatever it reaches is reported exactly.
    BOOST_TEST(unweighted_error(frames, pca.basis.size() - 1) > tolerance * options.scale);
    auto fewer = options;
    fewer.max_components = static_cast<int>(pca.basis.size()) - 1;
    const auto smaller = compress_frames(frames, fewer);
    BOOST_TEST(smaller.basis.size() <= pca.basis.size() - 1);
    BOOST_TEST(std::abs(reconstruction_error(frames, smaller) - smaller.max_error) <= 1e-9 * (1 + smaller.max_error));
    BOOST_TEST(smaller.met_tolerance == (smaller.max_error <= tolerance * options.scale));
    BOOST_TEST(smaller.max_error <= unweighted_error(frames, pca.basis.size() - 1) * (1 + 1e-9));
  }
}

BOOST_AUTO_TEST_CASE(zero_input_gives_no_components) {
  std::vector<Positions> frames(7);
  for (auto& f : frames) f.assign(50, 0.0);
  const auto pca = compress_frames(frames, {});
  BOOST_TEST(pca.basis.empty());
  BOOST_TEST(pca.met_tolerance);
  BOOST_TEST(pca.max_error == 0.0);
  BOOST_TEST(pca.coefficients.size() == frames.size());
  for (const auto& c : pca.coefficients) BOOST_TEST(c.empty());

  const auto none = compress_frames(std::span<const Positions>{}, {});
  BOOST_TEST(none.basis.empty());
  BOOST_TEST(none.met_tolerance);
}

BOOST_AUTO_TEST_CASE(small_input_needs_no_components) {
  std::mt19937 rng(5);
  std::vector<Positions> frames{random_field(40, rng, 1e-7), random_field(40, rng, 1e-7)};
  const auto pca = compress_frames(frames, {.tolerance = 1e-4, .scale = 1.0});
  BOOST_TEST(pca.basis.empty());
  BOOST_TEST(pca.met_tolerance);
}

BOOST_AUTO_TEST_CASE(cap_is_respected_and_reported) {
  std::mt19937 rng(7);
  std::vector<Positions> frames;
  for (int f = 0; f < 30; ++f) frames.push_back(random_field(100, rng));
  const auto pca = compress_frames(frames, {.tolerance = 1e-12, .scale = 1.0, .max_components = 4});
  BOOST_TEST(pca.basis.size() == 4u);
  BOOST_TEST(!pca.met_tolerance);
  BOOST_TEST(pca.max_error > 1e-12);
  BOOST_TEST(std::abs(reconstruction_error(frames, pca) - pca.max_error) <= 1e-9);

  const auto none = compress_frames(frames, {.tolerance = 1e-12, .scale = 1.0, .max_components = 0});
  BOOST_TEST(none.basis.empty());
  BOOST_TEST(!none.met_tolerance);
}

BOOST_AUTO_TEST_CASE(more_frames_than_dimensions) {
  std::mt19937 rng(11);
  std::vector<Positions> frames;
  for (int f = 0; f < 40; ++f) frames.push_back(random_field(4, rng));  // 12 dimensions
  const auto pca = compress_frames(frames, {.tolerance = 1e-10, .scale = 1.0, .max_components = 32});
  BOOST_TEST(pca.met_tolerance);
  BOOST_TEST(pca.basis.size() <= 12u);
  BOOST_TEST(reconstruction_error(frames, pca) <= 1e-10);
}

BOOST_AUTO_TEST_CASE(duplicated_and_scaled_frames_are_rank_deficient) {
  std::mt19937 rng(13);
  const Positions a = random_field(120, rng), b = random_field(120, rng);
  std::vector<Positions> frames{a, b, a, b, a};
  for (std::size_t i = 0; i < a.size(); ++i) {
    frames[2].set(i, {2 * a.x[i], 2 * a.y[i], 2 * a.z[i]});
    frames[4].set(i, {a.x[i] - b.x[i], a.y[i] - b.y[i], a.z[i] - b.z[i]});
  }
  const auto pca = compress_frames(frames, {.tolerance = 1e-10, .scale = 1.0});
  BOOST_TEST(pca.basis.size() == 2u);
  BOOST_TEST(reconstruction_error(frames, pca) <= 1e-10);
}

BOOST_AUTO_TEST_CASE(gathered_frames_equal_contiguous_frames_bit_for_bit) {
  std::mt19937 rng(17);
  std::vector<Positions> fields{random_field(500, rng), random_field(500, rng), random_field(500, rng)};
  const auto frames = combine(fields, 25, rng, {1.0, 0.1, 0.01});
  std::vector<const Positions*> pointers;
  for (const auto& f : frames) pointers.push_back(&f);
  const PcaOptions options{.tolerance = 1e-6, .scale = 1.0};
  const auto a = compress_frames(frames, options);
  const auto b = compress_frames(std::span<const Positions* const>(pointers), options);
  const auto c = compress_frames(frames, options);
  BOOST_TEST((a.basis == b.basis));
  BOOST_TEST((a.coefficients == b.coefficients));
  BOOST_TEST((a.basis == c.basis));
  BOOST_TEST(a.max_error == c.max_error);
}

BOOST_AUTO_TEST_CASE(one_thread_and_two_threads_give_the_same_bits) {
  // Enough vertices for several chunks of blocks, a binding cap so that the reweighting rounds run.
  std::mt19937 rng(29);
  std::vector<Positions> fields;
  for (int r = 0; r < 12; ++r) fields.push_back(random_field(9000, rng, std::pow(0.5, r)));
  const auto frames = combine(fields, 40, rng, std::vector<double>(fields.size(), 1.0));
  const PcaOptions options{.tolerance = 1e-9, .scale = 1.0, .max_components = 6};
  PcaResult serial, parallel;
  {
    const ThreadLimit one(1);
    serial = compress_frames(frames, options);
  }
  {
    const ThreadLimit two(2);
    parallel = compress_frames(frames, options);
  }
  BOOST_TEST(serial.basis.size() == 6u);
  BOOST_TEST(!serial.met_tolerance);
  BOOST_TEST((serial.basis == parallel.basis));
  BOOST_TEST((serial.coefficients == parallel.coefficients));
  BOOST_TEST(serial.max_error == parallel.max_error);
}

BOOST_AUTO_TEST_CASE(compressed_corrections_keep_weights_in_unit_range_and_report_their_float_error) {
  std::mt19937 rng(19);
  constexpr std::size_t welded = 300;
  std::vector<Positions> fields{random_field(welded, rng, 0.01), random_field(welded, rng, 0.01),
                                random_field(welded, rng, 0.01)};
  CorrectiveFrames cf{.node = 2, .mesh = 1, .render_to_welded = {}, .scale = 1.5, .clips = {}};
  for (std::size_t r = 0; r < 2 * welded; ++r) cf.render_to_welded.push_back(static_cast<std::int32_t>(r % welded));
  for (int c = 0; c < 2; ++c) {
    auto& clip = cf.clips.emplace_back();
    clip.clip = c;
    clip.deltas = combine(fields, 20 + 5 * static_cast<std::size_t>(c), rng, {3.0, 1.0, 0.2});
    for (std::size_t f = 0; f < clip.deltas.size(); ++f) clip.times.push_back(static_cast<double>(f) / 30);
  }
  const MorphBakeOptions options{.tolerance = 1e-5, .max_targets = 8};
  const auto compressed = compress_corrections(std::vector<CorrectiveFrames>{cf}, options);
  BOOST_TEST_REQUIRE(compressed.targets.size() == 1u);
  const MorphTargets& mt = compressed.targets[0];
  const MorphMeshReport& report = compressed.meshes[0];
  BOOST_TEST(report.targets == 3);
  BOOST_TEST(report.met_tolerance);
  BOOST_TEST((mt.node == 2 && mt.mesh == 1 && mt.render_to_welded == cf.render_to_welded));
  BOOST_TEST_REQUIRE(mt.targets.size() == 3u);
  for (const auto& target : mt.targets) BOOST_TEST(target.size() == 3 * welded);
  BOOST_TEST_REQUIRE(mt.clips.size() == 2u);
  double worst = 0.0, largest_weight = 0.0;
  for (std::size_t c = 0; c < 2; ++c) {
    BOOST_TEST(mt.clips[c].clip == cf.clips[c].clip);
    BOOST_TEST((mt.clips[c].times == cf.clips[c].times));
    BOOST_TEST_REQUIRE(mt.clips[c].weights.size() == cf.clips[c].deltas.size());
    for (std::size_t f = 0; f < mt.clips[c].weights.size(); ++f) {
      const auto& w = mt.clips[c].weights[f];
      BOOST_TEST_REQUIRE(w.size() == 3u);
      for (const float x : w) largest_weight = std::max(largest_weight, static_cast<double>(std::abs(x)));
      const Positions& delta = cf.clips[c].deltas[f];
      for (std::size_t i = 0; i < welded; ++i) {
        double d[3] = {delta.x[i], delta.y[i], delta.z[i]};
        for (std::size_t k = 0; k < 3; ++k)
          for (std::size_t a = 0; a < 3; ++a) d[a] -= static_cast<double>(w[k]) * static_cast<double>(mt.targets[k][3 * i + a]);
        worst = std::max(worst, std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
      }
    }
  }
  BOOST_TEST(largest_weight <= 1.0);
  BOOST_TEST(largest_weight >= 0.999);  // each target is scaled so that its largest weight is ±1
  BOOST_TEST(report.max_error == worst / cf.scale);
  BOOST_TEST(report.max_error <= options.tolerance);
}

BOOST_AUTO_TEST_CASE(a_binding_cap_reweights_towards_the_worst_frames_and_never_does_worse) {
  // Many frames of a smooth low-rank field plus a few frames each with its own localised bump:
  // plain PCA spends its components on the bulk, the minimax reweighting on the outliers.
  std::mt19937 rng(23);
  constexpr std::size_t n = 400;
  std::vector<Positions> fields;
  for (int r = 0; r < 6; ++r) fields.push_back(random_field(n, rng));
  auto frames = combine(fields, 60, rng, {1.0, 0.5, 0.25, 0.12, 0.06, 0.03});
  for (std::size_t f = 0; f < 6; ++f) {
    Positions bump;
    bump.assign(n, 0.0);
    for (std::size_t i = 40 * f; i < 40 * f + 8; ++i) bump.set(i, {0.4, -0.3, 0.2});
    frames.push_back(bump);
  }
  constexpr int cap = 6;
  const PcaOptions options{.tolerance = 1e-6, .scale = 1.0, .max_components = cap};
  const auto pca = compress_frames(frames, options);
  BOOST_TEST(pca.basis.size() == static_cast<std::size_t>(cap));
  BOOST_TEST(!pca.met_tolerance);
  BOOST_TEST(std::abs(reconstruction_error(frames, pca) - pca.max_error) <= 1e-12);
  for (std::size_t a = 0; a < pca.basis.size(); ++a)
    for (std::size_t b = 0; b < pca.basis.size(); ++b) BOOST_TEST(std::abs(dot(pca.basis[a], pca.basis[b]) - (a == b)) <= 1e-10);

  const double plain = unweighted_error(frames, cap);
  BOOST_TEST_MESSAGE("cap " << cap << ": unweighted max error " << plain << ", reweighted " << pca.max_error);
  BOOST_TEST(pca.max_error < plain);
}
