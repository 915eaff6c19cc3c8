#include "corrector_impl.hpp"
#include "../detail/enum_names.hpp"
#include "../detail/union_find.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <fmt/core.h>
#include <limits>
#include <numeric>
#include <tuple>
#include <utility>

#include "volskin/core/error.hpp"
#include "volskin/core/mesh/volume.hpp"

namespace volskin {

using namespace corrector_detail;

namespace corrector_detail {

/// One corner of a layout triangle: the point, its region and the opposite edge (j, k).
struct Corner {
  std::int32_t point, region, j, k;
};

/// One (point, region) pair of the sorted corners: its corner range.
struct SlotKey {
  std::int32_t point, region;
  std::size_t first, last;  // corner range
};

} // namespace corrector_detail

namespace {

/// Chains the opposite edges (j, k) of one slot's corners head to tail into fans, and appends them
/// as gather rows of record offsets.
void emit_rows(std::vector<std::pair<std::int32_t, std::int32_t>> pairs, std::vector<std::int32_t>& rows) {
  std::vector<std::uint8_t> used(pairs.size(), 0);
  std::vector<std::int32_t> chain;
  for (std::size_t left = pairs.size(); left > 0;) {
    std::size_t start = pairs.size();
    for (std::size_t p = 0; p < pairs.size() && start == pairs.size(); ++p) {
      if (used[p]) continue;
      bool has_predecessor = false;
      for (std::size_t q = 0; q < pairs.size() && !has_predecessor; ++q)
        has_predecessor = !used[q] && q != p && pairs[q].second == pairs[p].first;
      if (!has_predecessor) start = p;
    }
    if (start == pairs.size()) start = static_cast<std::size_t>(std::find(used.begin(), used.end(), 0) - used.begin());
    used[start] = 1;
    --left;
    chain.assign({pairs[start].first, pairs[start].second});
    for (bool extended = true; extended;) {
      extended = false;
      for (std::size_t p = 0; p < pairs.size(); ++p)
        if (!used[p] && pairs[p].first == chain.back()) {
          used[p] = 1;
          --left;
          chain.push_back(pairs[p].second);
          extended = true;
          break;
        }
    }
    for (std::size_t begin = 0; begin + 1 < chain.size(); begin += row_length - 1)
      for (std::size_t e = 0; e < static_cast<std::size_t>(row_length); ++e)
        rows.push_back(static_cast<std::int32_t>(record) * chain[std::min(begin + e, chain.size() - 1)]);
  }
}

/// Breadth-first rank of every mesh vertex over the layout's edges (neighbours stay close in the
/// packed copy, so the gather passes find their records in cache).
std::vector<std::int32_t> breadth_first_rank(const VolumeLayout& layout) {
  const std::size_t n = layout.vertex_count;
  std::vector<std::int32_t> offsets(n + 1, 0), adjacency;
  for (const Triangle& t : layout.triangles)
    for (int c = 0; c < 3; ++c)
      if (static_cast<std::size_t>(t[c]) < n && static_cast<std::size_t>(t[(c + 1) % 3]) < n)
        ++offsets[static_cast<std::size_t>(t[c]) + 1];
  for (std::size_t v = 0; v < n; ++v) offsets[v + 1] += offsets[v];
  adjacency.resize(static_cast<std::size_t>(offsets[n]));
  std::vector<std::int32_t> fill(offsets.begin(), offsets.end() - 1);
  for (const Triangle& t : layout.triangles)
    for (int c = 0; c < 3; ++c)
      if (static_cast<std::size_t>(t[c]) < n && static_cast<std::size_t>(t[(c + 1) % 3]) < n)
        adjacency[static_cast<std::size_t>(fill[static_cast<std::size_t>(t[c])]++)] = t[(c + 1) % 3];
  std::vector<std::int32_t> rank(n, -1), queue;
  queue.reserve(n);
  std::int32_t next = 0;
  for (std::size_t seed = 0; seed < n; ++seed) {
    if (rank[seed] >= 0) continue;
    queue.assign(1, static_cast<std::int32_t>(seed));
    rank[seed] = next++;
    for (std::size_t head = 0; head < queue.size(); ++head) {
      const auto v = static_cast<std::size_t>(queue[head]);
      for (auto e = offsets[v]; e < offsets[v + 1]; ++e) {
        const auto w = static_cast<std::size_t>(adjacency[static_cast<std::size_t>(e)]);
        if (rank[w] < 0) {
          rank[w] = next++;
          queue.push_back(static_cast<std::int32_t>(w));
        }
      }
    }
  }
  return rank;
}

/// The corners of the layout's triangles, then a corner (without an opposite edge) for every
/// centroid member in every region its centroid has a slot in, to receive its gradient.
std::vector<Corner> layout_corners(const VolumeLayout& layout) {
  const std::size_t N = layout.vertex_count;
  std::vector<Corner> corners;
  corners.reserve(3 * layout.triangles.size());
  for (std::size_t t = 0; t < layout.triangles.size(); ++t) {
    const Triangle& tri = layout.triangles[t];
    for (int c = 0; c < 3; ++c) corners.push_back({tri[c], layout.triangle_region[t], tri[(c + 1) % 3], tri[(c + 2) % 3]});
  }
  // Centroid members need a slot in every region their centroid has one, to receive its gradient.
  std::vector<std::pair<std::int32_t, std::int32_t>> keys;
  for (const Corner& c : corners) keys.emplace_back(c.point, c.region);
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  for (std::size_t c = layout.centroids.size(); c-- > 0;) {
    const auto point = static_cast<std::int32_t>(N + c);
    const auto first = std::lower_bound(keys.begin(), keys.end(), std::make_pair(point, std::int32_t{-1}));
    for (auto it = first; it != keys.end() && it->first == point; ++it)
      for (const auto member : layout.centroids[c])
        if (!std::binary_search(keys.begin(), keys.end(), std::make_pair(member, it->second))) {
          corners.push_back({member, it->second, -1, -1});
          keys.insert(std::lower_bound(keys.begin(), keys.end(), std::make_pair(member, it->second)),
                      {member, it->second});
        }
  }
  return corners;
}

/// Sorts the corners by (point, region) and returns the key of each pair with its corner range.
std::vector<SlotKey> slot_keys(std::vector<Corner>& corners) {
  std::stable_sort(corners.begin(), corners.end(), [](const Corner& a, const Corner& b) {
    return std::tie(a.point, a.region) < std::tie(b.point, b.region);
  });
  std::vector<SlotKey> keys;
  for (std::size_t i = 0; i < corners.size(); ++i)
    if (i == 0 || corners[i].point != corners[i - 1].point || corners[i].region != corners[i - 1].region)
      keys.push_back({corners[i].point, corners[i].region, i, i});
  for (std::size_t k = 0; k < keys.size(); ++k) keys[k].last = k + 1 < keys.size() ? keys[k + 1].first : corners.size();
  return keys;
}

/// Slot order: by group; mesh vertices first (breadth-first rank, then region), then centroids and
/// anchors (point id, then region). Returns the keys' indices in that order.
std::vector<std::size_t> slot_order(const VolumeLayout& layout, const std::vector<SlotKey>& keys,
                                    const std::vector<std::int32_t>& group_of) {
  const std::size_t N = layout.vertex_count;
  const std::vector<std::int32_t> rank = breadth_first_rank(layout);
  std::vector<std::size_t> order(keys.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  const auto sort_key = [&](std::size_t i) {
    const SlotKey& k = keys[i];
    const bool mesh = static_cast<std::size_t>(k.point) < N;
    return std::make_tuple(group_of[static_cast<std::size_t>(k.region)], mesh ? 0 : 1,
                           mesh ? rank[static_cast<std::size_t>(k.point)] : k.point, k.region);
  };
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return sort_key(a) < sort_key(b); });
  return order;
}

/// The slot of (point, region), which must have one.
std::int32_t find_slot(const std::vector<SlotKey>& keys, const std::vector<std::int32_t>& slot_of_key, std::int32_t point,
                       std::int32_t region) {
  const auto it = std::lower_bound(keys.begin(), keys.end(), std::make_pair(point, region), [](const SlotKey& k, const auto& key) {
    return std::make_pair(k.point, k.region) < key;
  });
  assert(it != keys.end() && it->point == point && it->region == region);
  return slot_of_key[static_cast<std::size_t>(it - keys.begin())];
}

} // namespace

std::vector<std::int32_t> VolumeCorrector::Impl::couple_groups(const std::vector<SlotKey>& keys) {
  const std::size_t N = vertex_count, R = region_count;
  detail::UnionFind sets(R);
  for (std::size_t k = 1; k < keys.size(); ++k)
    if (keys[k].point == keys[k - 1].point && static_cast<std::size_t>(keys[k].point) < N)
      sets.unite(static_cast<std::size_t>(keys[k].region), static_cast<std::size_t>(keys[k - 1].region));
  std::vector<std::int32_t> group_of(R, -1);
  for (std::size_t r = 0; r < R; ++r) {
    const std::size_t root = sets.find(r);
    if (group_of[root] < 0) {
      group_of[root] = static_cast<std::int32_t>(groups.size());
      groups.emplace_back();
    }
    group_of[r] = group_of[root];
    groups[static_cast<std::size_t>(group_of[r])].regions.push_back(static_cast<std::int32_t>(r));
  }
  for (auto& g : groups) {
    std::size_t axes = 0;
    for (const auto r : g.regions) axes += method[static_cast<std::size_t>(r)] == Method::axes;
    if (axes != 0 && axes != g.regions.size())
      throw OptionError(fmt::format("the axes method cannot be mixed with other methods in regions that share "
                                    "vertices ({} of {} coupled regions use axes): use one method for them",
                                    axes, g.regions.size()));
    g.axes = axes != 0;
    g.fused = !g.axes && g.regions.size() == 1;  // and no centroids: see the pushes in group_ranges
  }
  return group_of;
}

void VolumeCorrector::Impl::bound_regions(const std::vector<SlotKey>& keys, const Positions& rest) {
  const std::size_t N = vertex_count, R = region_count;
  std::vector<std::array<double, 6>> box(R, {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                                             std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                                             -std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()});
  std::vector<std::size_t> region_vertices(R, 0), region_movable(R, 0);
  for (const SlotKey& k : keys) {
    if (static_cast<std::size_t>(k.point) >= N) continue;
    const auto v = static_cast<std::size_t>(k.point), r = static_cast<std::size_t>(k.region);
    const double p[3] = {rest.x[v], rest.y[v], rest.z[v]};
    for (int a = 0; a < 3; ++a) {
      box[r][a] = std::min(box[r][a], p[a]);
      box[r][3 + a] = std::max(box[r][3 + a], p[a]);
    }
    ++region_vertices[r];
    region_movable[r] += gamma[v] > 0;
  }
  movable.assign(R, 0.0);
  gamma_zero.assign(R, 1);
  std::vector<double> size(R, 0.0);
  for (std::size_t r = 0; r < R; ++r) {
    if (region_vertices[r] > 0) {
      movable[r] = static_cast<double>(region_movable[r]) / static_cast<double>(region_vertices[r]);
      size[r] = std::hypot(box[r][3] - box[r][0], box[r][4] - box[r][1], box[r][5] - box[r][2]);
    }
    gamma_zero[r] = region_movable[r] == 0;
  }
  bound.assign(N, std::numeric_limits<double>::infinity());
  if (options.max_step > 0)
    for (const SlotKey& k : keys)
      if (static_cast<std::size_t>(k.point) < N) {
        double& b = bound[static_cast<std::size_t>(k.point)];
        b = std::min(b, options.max_step * size[static_cast<std::size_t>(k.region)]);
      }
}

std::vector<std::int32_t> VolumeCorrector::Impl::emit_slots(const std::vector<Corner>& corners, const std::vector<SlotKey>& keys,
                                                            const std::vector<std::size_t>& order) {
  slot_rows.push_back(0);
  std::vector<std::int32_t> slot_of_key(keys.size());
  for (std::size_t s = 0; s < order.size(); ++s) {
    const SlotKey& k = keys[order[s]];
    slot_of_key[order[s]] = static_cast<std::int32_t>(s);
    slot_point.push_back(k.point);
    slot_region.push_back(k.region);
    std::vector<std::pair<std::int32_t, std::int32_t>> pairs;
    for (std::size_t c = k.first; c < k.last; ++c)
      if (corners[c].j >= 0) pairs.emplace_back(corners[c].j, corners[c].k);
    emit_rows(std::move(pairs), rows);
    slot_rows.push_back(static_cast<std::int32_t>(rows.size() / row_length));
  }
  return slot_of_key;
}

void VolumeCorrector::Impl::group_ranges(const std::vector<SlotKey>& keys, const std::vector<std::int32_t>& group_of,
                                         const std::vector<std::int32_t>& slot_of_key) {
  const std::size_t N = vertex_count, R = region_count;
  const auto slot_count = static_cast<std::int32_t>(slot_point.size());
  // Group ranges, vertex runs, local region indices, pushes.
  slot_local.resize(static_cast<std::size_t>(slot_count));
  for (std::size_t gi = 0; gi < groups.size(); ++gi) {
    Group& g = groups[gi];
    std::vector<std::int32_t> local(R, -1);
    for (std::size_t i = 0; i < g.regions.size(); ++i) local[static_cast<std::size_t>(g.regions[i])] = static_cast<std::int32_t>(i);
    std::int32_t s = 0;
    while (s < slot_count && group_of[static_cast<std::size_t>(slot_region[static_cast<std::size_t>(s)])] < static_cast<std::int32_t>(gi)) ++s;
    g.slot_begin = s;
    g.vertex_begin = static_cast<std::int32_t>(run_vertex.size());
    for (; s < slot_count && group_of[static_cast<std::size_t>(slot_region[static_cast<std::size_t>(s)])] == static_cast<std::int32_t>(gi) &&
           static_cast<std::size_t>(slot_point[static_cast<std::size_t>(s)]) < N; ++s) {
      if (s == g.slot_begin || slot_point[static_cast<std::size_t>(s)] != slot_point[static_cast<std::size_t>(s) - 1]) {
        run_begin.push_back(s);
        run_vertex.push_back(slot_point[static_cast<std::size_t>(s)]);
      }
    }
    g.real_end = s;
    g.vertex_end = static_cast<std::int32_t>(run_vertex.size());
    for (; s < slot_count && group_of[static_cast<std::size_t>(slot_region[static_cast<std::size_t>(s)])] == static_cast<std::int32_t>(gi); ++s) {
      const auto point = static_cast<std::size_t>(slot_point[static_cast<std::size_t>(s)]);
      if (point < layout.anchor_begin()) g.centroids.push_back(static_cast<std::int32_t>(point - N));
    }
    g.slot_end = s;
    for (auto k = g.slot_begin; k < g.slot_end; ++k)
      slot_local[static_cast<std::size_t>(k)] = local[static_cast<std::size_t>(slot_region[static_cast<std::size_t>(k)])];
    std::sort(g.centroids.begin(), g.centroids.end());
    g.centroids.erase(std::unique(g.centroids.begin(), g.centroids.end()), g.centroids.end());
    g.push_begin = static_cast<std::int32_t>(pushes.size());
    for (auto c = g.centroids.rbegin(); c != g.centroids.rend(); ++c) {
      const auto point = static_cast<std::int32_t>(N) + *c;
      const auto& members = layout.centroids[static_cast<std::size_t>(*c)];
      const double weight = 1.0 / static_cast<double>(members.size());
      for (const auto r : g.regions) {
        const auto it = std::lower_bound(keys.begin(), keys.end(), std::make_pair(point, r), [](const SlotKey& k, const auto& key) {
          return std::make_pair(k.point, k.region) < key;
        });
        if (it == keys.end() || it->point != point || it->region != r) continue;
        const std::int32_t source = slot_of_key[static_cast<std::size_t>(it - keys.begin())];
        for (const auto member : members) pushes.push_back({find_slot(keys, slot_of_key, member, r), source, weight});
      }
    }
    g.push_end = static_cast<std::int32_t>(pushes.size());
    g.fused = g.fused && g.push_begin == g.push_end;
  }
}

void VolumeCorrector::Impl::number_vertices() {
  const std::size_t N = vertex_count;
  // Internal numbering of the mesh vertices: in slot order (group by group, breadth first), so that
  // the records each pass gathers and updates stream through memory; vertices outside the layout last.
  vertex_of.reserve(N);
  std::vector<std::int32_t> internal(N, -1);
  for (const auto point : slot_point)
    if (static_cast<std::size_t>(point) < N && internal[static_cast<std::size_t>(point)] < 0) {
      internal[static_cast<std::size_t>(point)] = static_cast<std::int32_t>(vertex_of.size());
      vertex_of.push_back(point);
    }
  for (std::size_t v = 0; v < N; ++v)
    if (internal[v] < 0) {
      internal[v] = static_cast<std::int32_t>(vertex_of.size());
      vertex_of.push_back(static_cast<std::int32_t>(v));
    }
  internal_of = internal;
  const auto to_internal = [&](std::int32_t point) {
    return static_cast<std::size_t>(point) < N ? internal[static_cast<std::size_t>(point)] : point;
  };
  for (auto& point : slot_point) point = to_internal(point);
  for (auto& v : run_vertex) v = to_internal(v);
  for (std::size_t run = 0; run < run_vertex.size(); ++run) assert(run_vertex[run] == static_cast<std::int32_t>(run));
  for (auto& e : rows) e = static_cast<std::int32_t>(record) * to_internal(e / static_cast<std::int32_t>(record));
  centroid_offsets.assign(1, 0);
  for (const auto& members : layout.centroids) {
    for (const auto member : members) centroid_members.push_back(to_internal(member));
    centroid_offsets.push_back(static_cast<std::int32_t>(centroid_members.size()));
  }
  std::vector<double> permuted(N);
  for (std::size_t i = 0; i < N; ++i) permuted[i] = gamma[static_cast<std::size_t>(vertex_of[i])];
  gamma.swap(permuted);
  for (std::size_t i = 0; i < N; ++i) permuted[i] = bound[static_cast<std::size_t>(vertex_of[i])];
  bound.swap(permuted);
  inv_bound_sq.resize(N);
  for (std::size_t i = 0; i < N; ++i) inv_bound_sq[i] = 1 / (bound[i] * bound[i]);
  // The groups that take the fused single-region step (as VolumeCorrector::correct decides).
  fused_slot.assign(N, 0);
  for (std::size_t gi = 0; gi < groups.size(); ++gi) {
    const Group& g = groups[gi];
    if (!g.fused) continue;
    for (auto v = g.vertex_begin; v < g.vertex_end; ++v)
      fused_slot[static_cast<std::size_t>(vertex_of[static_cast<std::size_t>(v)])] = static_cast<std::int32_t>(gi + 1);
  }
}

VolumeCorrector::VolumeCorrector(const VolumeLayout& layout, const Positions& rest, std::span<const double> gamma,
                                 std::span<const RegionMethod> methods, CorrectorOptions options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.layout = layout;
  m.options = options;
  m.vertex_count = layout.vertex_count;
  m.point_count = layout.point_count();
  m.region_count = layout.region_count;
  assert(gamma.size() == m.vertex_count && rest.size() == m.vertex_count && methods.size() == m.region_count);
  m.gamma.assign(gamma.begin(), gamma.end());
  for (const auto& rm : methods) m.method.push_back(rm.method);

  std::vector<Corner> corners = layout_corners(layout);
  const std::vector<SlotKey> keys = slot_keys(corners);
  const std::vector<std::int32_t> group_of = m.couple_groups(keys);
  m.bound_regions(keys, rest);
  const std::vector<std::int32_t> slot_of_key = m.emit_slots(corners, keys, slot_order(layout, keys, group_of));
  m.group_ranges(keys, group_of, slot_of_key);
  m.number_vertices();
}

VolumeCorrector::~VolumeCorrector() = default;
VolumeCorrector::VolumeCorrector(VolumeCorrector&&) noexcept = default;
VolumeCorrector& VolumeCorrector::operator=(VolumeCorrector&&) noexcept = default;

std::size_t VolumeCorrector::region_count() const noexcept { return impl_->region_count; }
std::size_t VolumeCorrector::vertex_count() const noexcept { return impl_->vertex_count; }
const CorrectorOptions& VolumeCorrector::options() const noexcept { return impl_->options; }
const VolumeLayout& VolumeCorrector::layout() const noexcept { return impl_->layout; }
std::span<const double> VolumeCorrector::movable_share() const noexcept { return impl_->movable; }
std::span<const double> VolumeCorrector::step_bound() const noexcept { return impl_->bound; }

void VolumeCorrector::ScratchDeleter::operator()(Scratch* scratch) const noexcept { delete scratch; }

VolumeCorrector::ScratchPtr VolumeCorrector::make_scratch() const {
  const Impl& m = *impl_;
  ScratchPtr s(new Scratch());
  const std::size_t S = m.slot_point.size(), N = m.vertex_count, R = m.region_count;
  const auto aligned = [&](std::vector<double>& storage) {
    storage.assign(record * m.point_count + 8, 0.0);
    double* p = storage.data();
    return p + (64 - reinterpret_cast<std::uintptr_t>(p) % 64) % 64 / sizeof(double);
  };
  s->packed = aligned(s->packed_storage);
  s->dpacked = aligned(s->dpacked_storage);
  for (auto* v : {&s->gx, &s->gy, &s->gz, &s->hx, &s->hy, &s->hz, &s->dx, &s->dy, &s->dz}) v->assign(S, 0.0);
  s->u = aligned(s->u_storage);
  s->frame_gamma.assign(N, 0.0);
  s->volume.assign(R, 0.0);
  s->delta.assign(R, 0.0);
  s->target.assign(R, 0.0);
  s->share.assign(3 * R, 0.0);
  s->optimal.assign(R, 0.0);
  s->active.assign(R, 0);
  s->held.assign(R, 0);
  s->dirty.assign(m.groups.size(), 1);
  s->step.assign(m.groups.size(), 0.0);
  s->pending.assign(m.groups.size(), 0);
  s->solves.resize(m.groups.size());
  for (std::size_t g = 0; g < m.groups.size(); ++g) {
    const auto n = static_cast<Eigen::Index>(m.groups[g].regions.size());
    if (n < 2) continue;
    auto& solve = s->solves[g];
    solve.matrix = Eigen::MatrixXd::Zero(n, n);
    solve.rhs = Eigen::VectorXd::Zero(n);
    solve.lambda = Eigen::VectorXd::Zero(n);
    solve.ldlt.compute(solve.matrix);  // sizes it; assigning LDLT(n) would read its uninitialised info()
    solve.lu = Eigen::PartialPivLU<Eigen::MatrixXd>(n);
  }
  return s;
}

std::vector<double> VolumeCorrector::region_volumes(const Positions& positions,
                                                    std::span<const std::array<double, 3>> anchors,
                                                    const std::array<double, 3>& origin) const {
  Positions points;
  layout_points(impl_->layout, positions, anchors, points);
  return layout_volumes(impl_->layout, points, origin);
}

Status CorrectionResult::worst() const noexcept {
  Status w = Status::ok;
  for (const Status s : status) w = std::max(w, s);
  return w;
}

namespace {

constexpr detail::EnumName<Method> method_names[] = {
    {Method::none, "none"}, {Method::axes, "axes"}, {Method::gradient, "gradient"}, {Method::normal, "normal"}};
constexpr detail::EnumName<AxesSplit> axes_split_names[] = {{AxesSplit::gram, "gram"}, {AxesSplit::equal, "equal"}};
constexpr detail::EnumName<Status> status_names[] = {
    {Status::ok, "ok"}, {Status::gamma_zero, "gamma_zero"}, {Status::no_gradient, "no_gradient"},
    {Status::step_limited, "step_limited"}, {Status::not_converged, "not_converged"}, {Status::non_finite, "non_finite"}};

} // namespace

std::string to_string(Method method) { return detail::name_of(method_names, method); }

std::string to_string(AxesSplit split) { return detail::name_of(axes_split_names, split); }

std::string to_string(Status status) { return detail::name_of(status_names, status); }

Method parse_method(const std::string& text) {
  return detail::value_named(method_names, text,
                             "unknown correction method '" + text + "' (expected none, axes, gradient or normal)");
}

AxesSplit parse_axes_split(const std::string& text) {
  return detail::value_named(axes_split_names, text, "unknown axes split '" + text + "' (expected gram or equal)");
}

} // namespace volskin
