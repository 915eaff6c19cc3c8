#include "volskin/core/corrector/contact.hpp"

#include <algorithm>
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

std::size_t ContactField::proximity(const Positions& p, std::span<double> scale) const {
  const std::size_t n = rest_.size();
  std::fill(scale.begin(), scale.end(), 1.0);
  if (active_.empty() || !(cell_ > 0)) return 0;
  // A hashed uniform grid over every vertex of the posed frame (cell: the largest radius); each
  // bucket's vertices are stored together with what the search reads of them.
  struct Point {
    double x, y, z, rx, ry, rz;
    std::int32_t component, index;
  };
  thread_local std::vector<std::int64_t> cells;
  thread_local std::vector<std::int32_t> begin;
  thread_local std::vector<Point> points;
  std::size_t buckets = 1;
  while (buckets < 2 * n) buckets <<= 1;
  const std::size_t mask = buckets - 1;
  cells.resize(3 * n);
  begin.assign(buckets + 1, 0);
  points.resize(n);
  const double inv = 1.0 / cell_;
  const auto cell_of = [&](double v) {
    const double c = std::floor(v * inv);
    return static_cast<std::int64_t>(std::clamp(c, -4e15, 4e15));
  };
  std::size_t stored = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p.x[i]) || !std::isfinite(p.y[i]) || !std::isfinite(p.z[i])) {
      cells[3 * i] = std::numeric_limits<std::int64_t>::min();
      continue;
    }
    cells[3 * i] = cell_of(p.x[i]), cells[3 * i + 1] = cell_of(p.y[i]), cells[3 * i + 2] = cell_of(p.z[i]);
    ++begin[bucket(cells[3 * i], cells[3 * i + 1], cells[3 * i + 2], mask) + 1];
    ++stored;
  }
  for (std::size_t b = 0; b < buckets; ++b) begin[b + 1] += begin[b];
  {
    thread_local std::vector<std::int32_t> fill;
    fill.assign(begin.begin(), begin.end() - 1);
    for (std::size_t i = 0; i < n; ++i)
      if (cells[3 * i] != std::numeric_limits<std::int64_t>::min())
        points[static_cast<std::size_t>(fill[bucket(cells[3 * i], cells[3 * i + 1], cells[3 * i + 2], mask)]++)] = {
            p.x[i], p.y[i], p.z[i], rest_.x[i], rest_.y[i], rest_.z[i], component_[i], static_cast<std::int32_t>(i)};
  }
  // Each vertex against the cells its radius reaches (widened far beyond the rounding of x ± r), in
  // bucket order (neighbouring vertices read the same buckets). The nearest qualifying vertex does
  // not depend on the order the candidates are met in.
  std::size_t lowered = 0;
  for (std::size_t k = 0; k < stored; ++k) {
    const Point& a = points[k];
    const auto i = static_cast<std::size_t>(a.index);
    const double r = radius_[i];
    if (!(r > 0)) continue;
    const double r2 = r * r, far2 = 9 * r2;
    double best2 = r2;
    const double wide = r * (1 + 1e-6);
    const std::int64_t x0 = cell_of(a.x - wide - 1e-12 * std::abs(a.x)), x1 = cell_of(a.x + wide + 1e-12 * std::abs(a.x));
    const std::int64_t y0 = cell_of(a.y - wide - 1e-12 * std::abs(a.y)), y1 = cell_of(a.y + wide + 1e-12 * std::abs(a.y));
    const std::int64_t z0 = cell_of(a.z - wide - 1e-12 * std::abs(a.z)), z1 = cell_of(a.z + wide + 1e-12 * std::abs(a.z));
    for (std::int64_t cx = x0; cx <= x1; ++cx)
      for (std::int64_t cy = y0; cy <= y1; ++cy)
        for (std::int64_t cz = z0; cz <= z1; ++cz) {
          const std::size_t b = bucket(cx, cy, cz, mask);
          for (auto q = begin[b]; q < begin[b + 1]; ++q) {
            const Point& o = points[static_cast<std::size_t>(q)];
            if (o.index == a.index || o.component != a.component) continue;
            const double ex = o.x - a.x, ey = o.y - a.y, ez = o.z - a.z;
            const double d2 = ex * ex + ey * ey + ez * ez;
            if (!(d2 < best2)) continue;
            const double rx = o.rx - a.rx, ry = o.ry - a.ry, rz = o.rz - a.rz;
            if (rx * rx + ry * ry + rz * rz > far2) best2 = d2;
          }
        }
    if (best2 < r2) {
      scale[i] = smoothstep(std::sqrt(best2) / r);
      ++lowered;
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
