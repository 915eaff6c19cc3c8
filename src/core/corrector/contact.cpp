#include "volskin/core/corrector/contact.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "volskin/core/error.hpp"

namespace volskin {

namespace {

/// Bucket of a grid cell in a table of `mask + 1` buckets.
std::size_t bucket(std::int64_t x, std::int64_t y, std::int64_t z, std::size_t mask) {
  const auto h = static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4Full ^
                 static_cast<std::uint64_t>(z) * 0x165667B19E3779F9ull;
  return static_cast<std::size_t>(h ^ (h >> 29)) & mask;
}

/// A box (min x, y, z, max x, y, z) that holds nothing yet, and the same box grown by a point.
constexpr std::array<double, 6> empty_box{HUGE_VAL, HUGE_VAL, HUGE_VAL, -HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
void grow(std::array<double, 6>& box, double x, double y, double z) {
  const double c[3] = {x, y, z};
  for (std::size_t a = 0; a < 3; ++a) box[a] = std::min(box[a], c[a]), box[a + 3] = std::max(box[a + 3], c[a]);
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

} // namespace

std::string to_string(ContactMode mode) { return mode == ContactMode::off ? "off" : "avoid"; }

ContactMode parse_contact_mode(const std::string& text) {
  if (text == "off") return ContactMode::off;
  if (text == "avoid") return ContactMode::avoid;
  throw OptionError("--contact: expected off or avoid, got '" + text + "'");
}

std::string to_string(ContactScope scope) { return scope == ContactScope::clip ? "clip" : "frame"; }

ContactScope parse_contact_scope(const std::string& text) {
  if (text == "clip") return ContactScope::clip;
  if (text == "frame") return ContactScope::frame;
  throw OptionError("--contact-scope: expected clip or frame, got '" + text + "'");
}

std::vector<double> ContactField::mean_edge_length(const Positions& rest, std::span<const Triangle> triangles) {
  std::vector<double> sum(rest.size(), 0.0), count(rest.size(), 0.0);
  for (const Triangle& t : triangles)
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::size_t>(t[static_cast<std::size_t>(k)]);
      const auto b = static_cast<std::size_t>(t[static_cast<std::size_t>((k + 1) % 3)]);
      const double l = std::hypot(rest.x[a] - rest.x[b], rest.y[a] - rest.y[b], rest.z[a] - rest.z[b]);
      sum[a] += l, count[a] += 1;
      sum[b] += l, count[b] += 1;
    }
  for (std::size_t i = 0; i < sum.size(); ++i) sum[i] = count[i] > 0 ? sum[i] / count[i] : 0.0;
  return sum;
}

ContactField::ContactField(const Positions& rest, std::span<const Triangle> triangles, std::vector<double> radius,
                           std::span<const std::int32_t> component)
    : rest_(rest), radius_(std::move(radius)), component_(component.begin(), component.end()) {
  const std::size_t n = rest_.size();
  for (std::size_t i = 0; i < n; ++i)
    if (radius_[i] > 0 && std::isfinite(radius_[i]) && component_[i] >= 0) {
      active_.push_back(static_cast<std::int32_t>(i));
    } else {
      radius_[i] = 0;
    }
  for (const auto i : active_) cell_ = std::max(cell_, radius_[static_cast<std::size_t>(i)]);
  build_rest_cells();
  // Vertex rings (each undirected edge once per direction, neighbours sorted and unique).
  std::vector<std::pair<std::int32_t, std::int32_t>> edges;
  edges.reserve(triangles.size() * 6);
  for (const Triangle& t : triangles)
    for (int k = 0; k < 3; ++k) {
      const auto a = t[static_cast<std::size_t>(k)], b = t[static_cast<std::size_t>((k + 1) % 3)];
      edges.emplace_back(a, b);
      edges.emplace_back(b, a);
    }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  ring_begin_.assign(n + 1, 0);
  for (const auto& e : edges) ++ring_begin_[static_cast<std::size_t>(e.first) + 1];
  for (std::size_t i = 0; i < n; ++i) ring_begin_[i + 1] += ring_begin_[i];
  ring_.resize(edges.size());
  for (std::size_t k = 0; k < edges.size(); ++k) ring_[k] = edges[k].second;
}

void ContactField::build_rest_cells() {
  const std::size_t n = rest_.size();
  rest_cell_.assign(n, -1);
  by_rest_cell_.clear();
  rest_box_.clear();
  if (active_.empty() || !(cell_ > 0)) return;
  std::vector<double> radii;
  for (const auto i : active_) radii.push_back(radius_[static_cast<std::size_t>(i)]);
  std::nth_element(radii.begin(), radii.begin() + static_cast<std::ptrdiff_t>(radii.size() / 2), radii.end());
  const double median = radii[radii.size() / 2];
  const double inv = 1.0 / median;
  // Grid levels: the largest radius, halved while at least the median (four at most).
  level_cell_.assign(1, cell_);
  while (level_cell_.size() < 4 && level_cell_.back() / 2 >= median) level_cell_.push_back(level_cell_.back() / 2);
  level_of_.assign(n, 0);
  for (const auto i : active_) {
    auto& l = level_of_[static_cast<std::size_t>(i)];
    while (l + 1u < level_cell_.size() && level_cell_[l + 1u] >= radius_[static_cast<std::size_t>(i)]) ++l;
  }
  std::vector<std::pair<std::array<std::int64_t, 3>, std::int32_t>> keyed;
  for (std::size_t i = 0; i < n; ++i) {
    const std::array<double, 3> r{rest_.x[i], rest_.y[i], rest_.z[i]};
    if (!std::isfinite(r[0]) || !std::isfinite(r[1]) || !std::isfinite(r[2])) continue;
    std::array<std::int64_t, 3> key{};
    for (int k = 0; k < 3; ++k)
      key[static_cast<std::size_t>(k)] = static_cast<std::int64_t>(std::clamp(std::floor(r[static_cast<std::size_t>(k)] * inv), -4e15, 4e15));
    keyed.emplace_back(key, static_cast<std::int32_t>(i));
  }
  std::sort(keyed.begin(), keyed.end());
  for (std::size_t k = 0; k < keyed.size(); ++k) {
    if (k == 0 || keyed[k].first != keyed[k - 1].first) rest_box_.push_back(empty_box);
    const auto i = static_cast<std::size_t>(keyed[k].second);
    rest_cell_[i] = static_cast<std::int32_t>(rest_box_.size() - 1);
    by_rest_cell_.push_back(keyed[k].second);
    grow(rest_box_.back(), rest_.x[i], rest_.y[i], rest_.z[i]);
  }
  for (std::size_t i = 0; i < n; ++i)
    if (rest_cell_[i] < 0) by_rest_cell_.push_back(static_cast<std::int32_t>(i));
}

namespace {

/// A posed vertex in the proximity grid, with what the search reads of it.
struct GridPoint {
  double x, y, z, rx, ry, rz;
  std::int32_t component, index, cell;
};

/// A stretch of one bucket's points from the same rest cell, with that cell's rest box and the box
/// of its posed points (the rest cell's, all buckets): what rules them out together.
struct GridRun {
  std::int32_t begin, end;
  std::array<double, 6> rest, posed;
};

/// One level of the posed frame's hashed grids (cell: `1 / inv`): per bucket its points, in runs of
/// the same rest cell.
struct GridLevel {
  std::vector<std::int64_t> cells;
  std::vector<std::int32_t> begin, run_begin;  ///< per bucket: its first point, its first run
  std::vector<GridPoint> points;
  std::vector<GridRun> runs;
  std::size_t mask = 0, stored = 0;
  double inv = 0;

  std::int64_t cell_of(double v) const {
    const double c = std::floor(v * inv);
    return static_cast<std::int64_t>(std::clamp(c, -4e15, 4e15));
  }
};

/// The posed frame's grids, one per level, and per rest cell the box of its posed points.
struct ProximityGrid {
  std::vector<GridLevel> levels;
  std::vector<std::array<double, 6>> posed_box;
};

/// Squared distance, as the search computes it, that no point of `box` can exceed from (x, y, z)
/// (rounding is monotonic: each point's computed difference lies between those to the box's faces).
double farthest_sq(const std::array<double, 6>& box, double x, double y, double z) {
  const double mx = std::max(std::abs(box[3] - x), std::abs(box[0] - x));
  const double my = std::max(std::abs(box[4] - y), std::abs(box[1] - y));
  const double mz = std::max(std::abs(box[5] - z), std::abs(box[2] - z));
  return mx * mx + my * my + mz * mz;
}

/// Squared distance, as the search computes it, below which no point of `box` can be from (x, y, z).
double nearest_sq(const std::array<double, 6>& box, double x, double y, double z) {
  const double dx = x < box[0] ? box[0] - x : x > box[3] ? x - box[3] : 0.0;
  const double dy = y < box[1] ? box[1] - y : y > box[4] ? y - box[4] : 0.0;
  const double dz = z < box[2] ? box[2] - z : z > box[5] ? z - box[5] : 0.0;
  return dx * dx + dy * dy + dz * dz;
}


/// Per rest cell, the box of the posed points of its vertices (those with finite coordinates).
void posed_boxes(const Positions& p, std::span<const std::int32_t> rest_cell, std::size_t cells,
                 std::vector<std::array<double, 6>>& boxes) {
  boxes.assign(cells, empty_box);
  for (std::size_t i = 0; i < p.size(); ++i)
    if (rest_cell[i] >= 0 && std::isfinite(p.x[i]) && std::isfinite(p.y[i]) && std::isfinite(p.z[i]))
      grow(boxes[static_cast<std::size_t>(rest_cell[i])], p.x[i], p.y[i], p.z[i]);
}

/// Fills `level` with the posed frame `p` (cell: `cell`): every vertex with finite posed
/// coordinates, bucket by bucket, each bucket's points in the order of `by_rest_cell`, so that the
/// points of one rest cell stand together in it as a run.
void fill_level(const Positions& p, const Positions& rest, std::span<const std::int32_t> component,
                std::span<const std::int32_t> by_rest_cell, std::span<const std::int32_t> rest_cell,
                std::span<const std::array<double, 6>> rest_box, std::span<const std::array<double, 6>> posed_box,
                double cell, GridLevel& level) {
  const std::size_t n = rest.size();
  std::size_t buckets = 1;
  while (buckets < 2 * n) buckets <<= 1;
  level.mask = buckets - 1;
  level.inv = 1.0 / cell;
  level.cells.resize(3 * n);
  level.begin.assign(buckets + 1, 0);
  level.points.resize(n);
  level.stored = 0;
  auto* cells = level.cells.data();
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p.x[i]) || !std::isfinite(p.y[i]) || !std::isfinite(p.z[i])) {
      cells[3 * i] = std::numeric_limits<std::int64_t>::min();
      continue;
    }
    cells[3 * i] = level.cell_of(p.x[i]), cells[3 * i + 1] = level.cell_of(p.y[i]), cells[3 * i + 2] = level.cell_of(p.z[i]);
    ++level.begin[bucket(cells[3 * i], cells[3 * i + 1], cells[3 * i + 2], level.mask) + 1];
    ++level.stored;
  }
  for (std::size_t b = 0; b < buckets; ++b) level.begin[b + 1] += level.begin[b];
  thread_local std::vector<std::int32_t> fill;
  fill.assign(level.begin.begin(), level.begin.end() - 1);
  for (const auto v : by_rest_cell) {
    const auto i = static_cast<std::size_t>(v);
    if (cells[3 * i] == std::numeric_limits<std::int64_t>::min()) continue;
    level.points[static_cast<std::size_t>(fill[bucket(cells[3 * i], cells[3 * i + 1], cells[3 * i + 2], level.mask)]++)] = {
        p.x[i], p.y[i], p.z[i], rest.x[i], rest.y[i], rest.z[i], component[i], v, rest_cell[i]};
  }
  level.runs.clear();
  level.run_begin.assign(buckets + 1, 0);
  const double inf = std::numeric_limits<double>::infinity();
  const std::array<double, 6> none{-inf, -inf, -inf, inf, inf, inf};  // rules nothing out
  for (std::size_t b = 0; b < buckets; ++b) {
    level.run_begin[b] = static_cast<std::int32_t>(level.runs.size());
    for (auto k = level.begin[b]; k < level.begin[b + 1]; ++k) {
      const std::int32_t c = level.points[static_cast<std::size_t>(k)].cell;
      if (k > level.begin[b] && c >= 0 && level.points[static_cast<std::size_t>(k) - 1].cell == c) {
        ++level.runs.back().end;
        continue;
      }
      const auto cu = static_cast<std::size_t>(c);
      level.runs.push_back({k, k + 1, c >= 0 ? rest_box[cu] : none, c >= 0 ? posed_box[cu] : none});
    }
  }
  level.run_begin[buckets] = static_cast<std::int32_t>(level.runs.size());
}

/// The squared distance to the nearest point of `level` within √best2 of `a` that was more than
/// √far2 from it at rest (`best2` itself when there is none). The result does not depend on the
/// order the candidates are met in; a run is passed over only where none of its points could
/// qualify (all near at rest, or none nearer than the best so far).
double nearest_far_point(const GridLevel& level, const GridPoint& a, double r, double best2, double far2) {
  const double wide = r * (1 + 1e-6);  // widened far beyond the rounding of x ± r
  const std::int64_t x0 = level.cell_of(a.x - wide - 1e-12 * std::abs(a.x)), x1 = level.cell_of(a.x + wide + 1e-12 * std::abs(a.x));
  const std::int64_t y0 = level.cell_of(a.y - wide - 1e-12 * std::abs(a.y)), y1 = level.cell_of(a.y + wide + 1e-12 * std::abs(a.y));
  const std::int64_t z0 = level.cell_of(a.z - wide - 1e-12 * std::abs(a.z)), z1 = level.cell_of(a.z + wide + 1e-12 * std::abs(a.z));
  for (std::int64_t cx = x0; cx <= x1; ++cx)
    for (std::int64_t cy = y0; cy <= y1; ++cy)
      for (std::int64_t cz = z0; cz <= z1; ++cz) {
        const std::size_t b = bucket(cx, cy, cz, level.mask);
        for (auto run = level.run_begin[b]; run < level.run_begin[b + 1]; ++run) {
          const GridRun& stretch = level.runs[static_cast<std::size_t>(run)];
          if (!(farthest_sq(stretch.rest, a.rx, a.ry, a.rz) > far2) || !(nearest_sq(stretch.posed, a.x, a.y, a.z) < best2))
            continue;
          for (auto q = stretch.begin; q < stretch.end; ++q) {
            const GridPoint& o = level.points[static_cast<std::size_t>(q)];
            if (o.index == a.index || o.component != a.component) continue;
            const double ex = o.x - a.x, ey = o.y - a.y, ez = o.z - a.z;
            const double d2 = ex * ex + ey * ey + ez * ez;
            if (!(d2 < best2)) continue;
            const double rx = o.rx - a.rx, ry = o.ry - a.ry, rz = o.rz - a.rz;
            if (rx * rx + ry * ry + rz * rz > far2) best2 = d2;
          }
        }
      }
  return best2;
}

} // namespace

std::size_t ContactField::proximity(const Positions& p, std::span<double> scale) const {
  std::fill(scale.begin(), scale.end(), 1.0);
  if (active_.empty() || !(cell_ > 0)) return 0;
  thread_local ProximityGrid grid;
  posed_boxes(p, rest_cell_, rest_box_.size(), grid.posed_box);
  grid.levels.resize(level_cell_.size());
  // Each vertex searches the level whose cell is the smallest at least its radius, in that level's
  // bucket order (neighbouring vertices read the same buckets).
  std::size_t lowered = 0;
  for (std::size_t l = 0; l < level_cell_.size(); ++l) {
    GridLevel& level = grid.levels[l];
    fill_level(p, rest_, component_, by_rest_cell_, rest_cell_, rest_box_, grid.posed_box, level_cell_[l], level);
    for (std::size_t k = 0; k < level.stored; ++k) {
      const GridPoint& a = level.points[k];
      const auto i = static_cast<std::size_t>(a.index);
      const double r = radius_[i];
      if (!(r > 0) || level_of_[i] != l) continue;
      const double r2 = r * r;
      const double best2 = nearest_far_point(level, a, r, r2, 9 * r2);
      if (best2 < r2) {
        scale[i] = smoothstep(std::sqrt(best2) / r);
        ++lowered;
      }
    }
  }
  return lowered;
}

void ContactField::suppress(std::span<const std::int32_t> faces, std::span<const Triangle> triangles, int rings,
                            std::span<double> scale) const {
  thread_local std::vector<std::int32_t> frontier, next, depth;
  depth.assign(rest_.size(), -1);
  frontier.clear();
  for (const auto f : faces)
    for (const auto v : triangles[static_cast<std::size_t>(f)])
      if (depth[static_cast<std::size_t>(v)] < 0) {
        depth[static_cast<std::size_t>(v)] = 0;
        scale[static_cast<std::size_t>(v)] = 0;
        frontier.push_back(v);
      }
  for (int k = 1; k <= rings && !frontier.empty(); ++k) {
    next.clear();
    const double cap = static_cast<double>(k) / (rings + 1);
    for (const auto v : frontier)
      for (auto e = ring_begin_[static_cast<std::size_t>(v)]; e < ring_begin_[static_cast<std::size_t>(v) + 1]; ++e) {
        const auto w = static_cast<std::size_t>(ring_[static_cast<std::size_t>(e)]);
        if (depth[w] >= 0) continue;
        depth[w] = k;
        scale[w] = std::min(scale[w], cap);
        next.push_back(static_cast<std::int32_t>(w));
      }
    frontier.swap(next);
  }
}

FacePairs added_pairs(const FacePairs& before, const FacePairs& after) {
  FacePairs out;
  std::set_difference(after.begin(), after.end(), before.begin(), before.end(), std::back_inserter(out));
  return out;
}

} // namespace volskin
