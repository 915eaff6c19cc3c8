// The per-frame solvers of VolumeCorrector: axes, gradient (exact cubic) and coupled Newton.
#include "corrector_group.hpp"
#include "../detail/compensated_sum.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>

namespace volskin {

using namespace corrector_detail;

/// Root of k0 + k1 t + k2 t² + k3 t³ nearest 0 on the side −k0/k1 points to (k1 > 0), by
/// bracketed Newton; the linear estimate when no sign change is found.
double corrector_detail::cubic_root_near_zero(double k0, double k1, double k2, double k3) {
  const auto f = [&](double t) { return k0 + t * (k1 + t * (k2 + t * k3)); };
  const auto df = [&](double t) { return k1 + t * (2 * k2 + t * 3 * k3); };
  const double linear = -k0 / k1;
  if (k0 == 0 || !std::isfinite(linear)) return 0;
  double lo = 0, hi = linear;
  bool bracketed = false;
  for (int k = 0; k < 64 && !bracketed; ++k) {
    if ((f(hi) > 0) != (k0 > 0)) bracketed = true;
    else lo = hi, hi *= 2;
  }
  if (!bracketed) return linear;
  const double flo = f(lo);
  double t = linear;
  if (!((t - lo) * (t - hi) <= 0)) t = 0.5 * (lo + hi);
  for (int k = 0; k < 200; ++k) {
    const double ft = f(t);
    if (ft == 0) return t;
    if ((ft > 0) == (flo > 0)) lo = t;
    else hi = t;
    const double d = df(t);
    double next = t - ft / d;
    if (!(d != 0) || !((next - lo) * (next - hi) <= 0)) next = 0.5 * (lo + hi);
    if (std::abs(next - t) <= 4e-16 * std::abs(t)) return next;
    t = next;
  }
  return t;
}

/// V_r of the group's regions from the gradients of every slot: (1/3) Σ q·∇V (V_r is homogeneous of
/// degree 3 in all its points), or Σ q_a ∂V/∂q_a along one axis (V_r is linear in each coordinate).
void GroupSolver::measure(int axis) {
  thread_local std::vector<detail::CompensatedSum> sums;
  sums.assign(region_count, {});
  const double* gs[3] = {scratch.gx.data(), scratch.gy.data(), scratch.gz.data()};
  // The sum of the region of the slots being added is held in registers until the region changes
  // (slots come region by region): the same additions in the same order.
  constexpr std::size_t none = std::numeric_limits<std::size_t>::max();
  std::size_t at = none;
  detail::CompensatedSum held;
  for (auto k = group.slot_begin; k < group.slot_end; ++k) {
    const double* q = rec(scratch.packed, k);
    const auto i = static_cast<std::size_t>(k);
    const double v = axis < 0 ? (q[0] * scratch.gx[i] + q[1] * scratch.gy[i] + q[2] * scratch.gz[i]) / 3 : q[axis] * gs[axis][i];
    const std::size_t l = local(k);
    if (l != at) {
      if (at != none) sums[at] = held;
      at = l, held = sums[l];
    }
    held.add(v);
  }
  if (at != none) sums[at] = held;
  for (std::size_t l = 0; l < region_count; ++l) scratch.volume[region(l)] = sums[l].value() * sixth;
}

void GroupSolver::gather_full() {
  corrector.gather3(group, scratch.packed, scratch.gx.data(), scratch.gy.data(), scratch.gz.data());
  measure(-1);
  corrector.push_back3(group, scratch.gx.data(), scratch.gy.data(), scratch.gz.data());
  full = true;
}

/// Solves matrix · λ = rhs over the group's active regions (the others get λ = 0).
void GroupSolver::solve_multipliers(bool symmetric) {
  const auto N = static_cast<Eigen::Index>(region_count);
  for (Eigen::Index l = 0; l < N; ++l) {
    if (scratch.active[region(static_cast<std::size_t>(l))] && solve.matrix(l, l) > 0) continue;
    solve.matrix.row(l).setZero();
    solve.matrix.col(l).setZero();
    solve.matrix(l, l) = 1;
    solve.rhs[l] = 0;
  }
  if (symmetric) {
    solve.ldlt.compute(solve.matrix);
    solve.lambda = solve.ldlt.solve(solve.rhs);
  } else {
    solve.lu.compute(solve.matrix);
    solve.lambda = solve.lu.solve(solve.rhs);
  }
  for (Eigen::Index l = 0; l < N; ++l)
    if (!std::isfinite(solve.lambda[l])) solve.lambda[l] = 0;
}

/// The first-order optimum u* = Γ Gᵀλ*, (G Γ Gᵀ) λ* = ΔV at the input frame: λ* into scratch.optimal
/// (per region), max |u*| into the result; returns ‖u*‖²_γ = ΔV·λ* (0 when nothing has to move).
double GroupSolver::optimum() {
  if (region_count == 1) {
    const std::size_t r = region(0);
    scratch.optimal[r] = 0;
    if (!scratch.active[r]) return 0;
    double gram = 0;
    for (auto k = group.slot_begin; k < group.real_end; ++k) {
      const auto i = static_cast<std::size_t>(k);
      gram += gamma[static_cast<std::size_t>(corrector.slot_point[i])] * (scratch.gx[i] * scratch.gx[i] + scratch.gy[i] * scratch.gy[i] + scratch.gz[i] * scratch.gz[i]);
    }
    gram *= sixth * sixth;
    if (!(gram > 0)) return 0;
    scratch.optimal[r] = scratch.delta[r] / gram;
  } else {
    gram_matrix([&](double gv, std::size_t a, std::size_t b) {
      return gv * (scratch.gx[a] * scratch.gx[b] + scratch.gy[a] * scratch.gy[b] + scratch.gz[a] * scratch.gz[b]);
    });
    for (std::size_t l = 0; l < region_count; ++l) solve.rhs[static_cast<Eigen::Index>(l)] = scratch.active[region(l)] ? scratch.delta[region(l)] : 0;
    solve_multipliers(true);
    for (std::size_t l = 0; l < region_count; ++l) scratch.optimal[region(l)] = solve.lambda[static_cast<Eigen::Index>(l)];
  }
  double optimal = 0, max_sq = 0;
  for (std::size_t l = 0; l < region_count; ++l) optimal += (scratch.active[region(l)] ? scratch.delta[region(l)] : 0) * scratch.optimal[region(l)];
  for (std::size_t l = 0; l < region_count; ++l)
    for (int a = 0; a < 3; ++a) scratch.share[3 * region(l) + static_cast<std::size_t>(a)] = 0;
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
    const double gv = gamma[static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)])];
    if (!(gv > 0)) continue;
    double ux = 0, uy = 0, uz = 0;
    for (auto k = corrector.run_begin[static_cast<std::size_t>(run)]; k < run_end(run); ++k) {
      const double w = gv * scratch.optimal[region(local(k))] * sixth;
      const auto i = static_cast<std::size_t>(k);
      ux += w * scratch.gx[i], uy += w * scratch.gy[i], uz += w * scratch.gz[i];
    }
    max_sq = std::max(max_sq, ux * ux + uy * uy + uz * uz);
    // Each region's volume change from each component of u*: the axes method's Gram split.
    for (auto k = corrector.run_begin[static_cast<std::size_t>(run)]; k < run_end(run); ++k) {
      const auto i = static_cast<std::size_t>(k);
      double* c = scratch.share.data() + 3 * region(local(k));
      c[0] += scratch.gx[i] * sixth * ux, c[1] += scratch.gy[i] * sixth * uy, c[2] += scratch.gz[i] * sixth * uz;
    }
  }
  result.optimal_max_displacement = std::max(result.optimal_max_displacement, std::sqrt(max_sq));
  return optimal > 0 ? optimal : 0;
}

/// Three exact steps, one per axis. The Gram split gives each axis the volume change the
/// first-order optimum makes along it (scratch.share, from optimum()), the axis with the most last;
/// the equal split ΔV/3 on x and y. The last axis takes the exact remainder.
std::array<int, 3> GroupSolver::axes_order() {
  double* share = scratch.share.data();  // [3 r + a]: the volume change assigned to axis a
  std::array<int, 3> order{0, 1, 2};
  if (corrector.options.axes_split == AxesSplit::gram) {
    std::array<double, 3> score{0, 0, 0};
    for (std::size_t l = 0; l < region_count; ++l) {
      const std::size_t r = region(l);
      const double total = std::abs(share[3 * r]) + std::abs(share[3 * r + 1]) + std::abs(share[3 * r + 2]);
      if (scratch.active[r] && scratch.delta[r] != 0 && !(total > 0)) {
        scratch.active[r] = 0;
        result.status[r] = Status::no_gradient;
      }
      for (std::size_t a = 0; a < 3; ++a) score[a] += total > 0 ? std::abs(share[3 * r + a]) / total : 0;
    }
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return score[static_cast<std::size_t>(a)] < score[static_cast<std::size_t>(b)]; });
  } else {
    for (std::size_t l = 0; l < region_count; ++l)
      for (std::size_t a = 0; a < 3; ++a) share[3 * region(l) + a] = scratch.delta[region(l)] / 3;
  }
  return order;
}

void GroupSolver::axis_step_single(int a, const double* ga) {
  double* ps[3] = {positions.x.data(), positions.y.data(), positions.z.data()};
  const std::size_t r = region(0);
  double gram = 0;
  for (auto k = group.slot_begin; k < group.real_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    gram += gamma[static_cast<std::size_t>(corrector.slot_point[i])] * ga[i] * ga[i];
  }
  const double lambda = scratch.active[r] && gram > 0 ? 6 * scratch.delta[r] / gram : 0.0;
  double change = 0;
  for (auto k = group.slot_begin; k < group.real_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const auto v = static_cast<std::size_t>(corrector.slot_point[i]);
    const double gv = gamma[v];
    if (!(gv > 0)) continue;
    const auto w = static_cast<std::size_t>(corrector.vertex_of[v]);
    const double old = ps[a][w];
    ps[a][w] = old + gv * ga[i] * lambda;
    const double moved = ps[a][w] - old;
    scratch.u[record * v + static_cast<std::size_t>(a)] += moved;
    double* q = scratch.packed + record * v;
    q[a] += moved;
    repeat_record(q);
    change += ga[i] * moved;
  }
  scratch.volume[r] += change * sixth;
}

void GroupSolver::axis_step_coupled(int a, const double* ga) {
  double* ps[3] = {positions.x.data(), positions.y.data(), positions.z.data()};
  gram_matrix([&](double gv, std::size_t k, std::size_t l) { return gv * ga[k] * ga[l]; });
  for (std::size_t l = 0; l < region_count; ++l) solve.rhs[static_cast<Eigen::Index>(l)] = scratch.delta[region(l)];
  solve_multipliers(true);
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
    const auto v = static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)]);
    const double gv = gamma[v];
    if (!(gv > 0)) continue;
    double u = 0;
    for (auto k = corrector.run_begin[static_cast<std::size_t>(run)]; k < run_end(run); ++k)
      u += solve.lambda[static_cast<Eigen::Index>(local(k))] * ga[static_cast<std::size_t>(k)];
    const auto w = static_cast<std::size_t>(corrector.vertex_of[v]);
    const double old = ps[a][w];
    ps[a][w] = old + gv * u * sixth;
    const double moved = ps[a][w] - old;
    scratch.u[record * v + static_cast<std::size_t>(a)] += moved;
    double* q = scratch.packed + record * v;
    q[a] += moved;
    repeat_record(q);
    for (auto k = corrector.run_begin[static_cast<std::size_t>(run)]; k < run_end(run); ++k)
      scratch.volume[region(local(k))] += ga[static_cast<std::size_t>(k)] * moved * sixth;
  }
}

void GroupSolver::axes() {
  const double* share = scratch.share.data();  // [3 r + a]: the volume change assigned to axis a
  const std::array<int, 3> order = axes_order();
  double* gs[3] = {scratch.gx.data(), scratch.gy.data(), scratch.gz.data()};
  for (int step = 0; step < 3; ++step) {
    const int a = order[static_cast<std::size_t>(step)];
    double* ga = gs[a];
    if (step > 0) {  // step 0 uses the gradient of the input frame, gathered and pushed already
      corrector.gather1(group, scratch.packed, a, ga);
      corrector.push_back1(group, ga);
    }
    for (std::size_t l = 0; l < region_count; ++l) {
      const std::size_t r = region(l);
      scratch.delta[r] = !scratch.active[r] ? 0.0 : step < 2 ? share[3 * r + static_cast<std::size_t>(a)] : scratch.target[r] - scratch.volume[r];
    }
    if (region_count == 1) axis_step_single(a, ga);
    else axis_step_coupled(a, ga);
    corrector.pack_centroids(group.centroids, scratch.packed);
  }
  result.iterations += 2;
}

/// One region: V(p + t d) along d = Γ ∇V is a cubic in t, exact from one more face pass.
void GroupSolver::cubic() {
  const std::size_t r = region(0);
  if (!scratch.active[r]) return;
  double c1 = 0;
  for (auto k = group.slot_begin; k < group.real_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const auto v = static_cast<std::size_t>(corrector.slot_point[i]);
    const double gv = gamma[v];
    double* d = scratch.dpacked + record * v;
    put_record(d, gv * scratch.gx[i], gv * scratch.gy[i], gv * scratch.gz[i]);
    c1 += d[0] * scratch.gx[i] + d[1] * scratch.gy[i] + d[2] * scratch.gz[i];
  }
  c1 *= sixth;
  if (!(c1 > 0)) {
    scratch.active[r] = 0;
    result.status[r] = Status::no_gradient;
    return;
  }
  corrector.pack_centroids(group.centroids, scratch.dpacked);
  corrector.gather3(group, scratch.dpacked, scratch.hx.data(), scratch.hy.data(), scratch.hz.data());
  detail::CompensatedSum c2, c3;
  for (auto k = group.slot_begin; k < group.slot_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const double* q = rec(scratch.packed, k);
    const double* d = rec(scratch.dpacked, k);
    c2.add(q[0] * scratch.hx[i] + q[1] * scratch.hy[i] + q[2] * scratch.hz[i]);
    c3.add(d[0] * scratch.hx[i] + d[1] * scratch.hy[i] + d[2] * scratch.hz[i]);
  }
  const double k2 = c2.value() * sixth, k3 = c3.value() * sixth / 3;
  const double k0 = scratch.volume[r] - scratch.target[r];
  const double t = cubic_root_near_zero(k0, c1, k2, k3);
  for (auto k = group.slot_begin; k < group.real_end; ++k) {
    const auto v = static_cast<std::size_t>(corrector.slot_point[static_cast<std::size_t>(k)]);
    if (!(gamma[v] > 0)) continue;
    const double* d = scratch.dpacked + record * v;
    move(v, t * d[0], t * d[1], t * d[2]);
  }
  scratch.volume[r] = scratch.target[r] + (k0 + t * (c1 + t * (k2 + t * k3)));
  result.iterations += 1;
}

/// Coupled regions: Newton on the multipliers of the fixed directions D_s (gradient: Γ ∇V_s;
/// normal: γ (∇V_s · n) n), J_rs = ∇V_r(p) · D_s, one face pass per step.
void GroupSolver::newton(bool normal) {
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
    const double gv = gamma[static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)])];
    double nx = 0, ny = 0, nz = 0;
    if (normal) {
      for (auto k = corrector.run_begin[static_cast<std::size_t>(run)]; k < run_end(run); ++k) {
        const auto i = static_cast<std::size_t>(k);
        nx += scratch.gx[i], ny += scratch.gy[i], nz += scratch.gz[i];
      }
      const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
      const double inv = len > 0 ? 1 / len : 0;
      nx *= inv, ny *= inv, nz *= inv;
    }
    for (auto k = corrector.run_begin[static_cast<std::size_t>(run)]; k < run_end(run); ++k) {
      const auto i = static_cast<std::size_t>(k);
      if (normal) {
        const double h = gv * (scratch.gx[i] * nx + scratch.gy[i] * ny + scratch.gz[i] * nz);
        scratch.dx[i] = h * nx, scratch.dy[i] = h * ny, scratch.dz[i] = h * nz;
      } else {
        scratch.dx[i] = gv * scratch.gx[i], scratch.dy[i] = gv * scratch.gy[i], scratch.dz[i] = gv * scratch.gz[i];
      }
    }
  }
  // Newton converges quadratically: one step more than the tolerance asks costs little and leaves
  // round-off, not the iteration, as the error.
  const double stop = 0.01 * corrector.options.tolerance;
  // The movable vertices' positions in run order while Newton steps, written back when it stops:
  // the steps stream through them instead of scattering into the mesh's arrays (the same sums).
  thread_local std::vector<double> held;
  held.resize(3 * static_cast<std::size_t>(group.vertex_end - group.vertex_begin));
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
    const auto v = static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)]);
    const auto w = static_cast<std::size_t>(corrector.vertex_of[v]);
    const std::size_t j = 3 * static_cast<std::size_t>(run - group.vertex_begin);
    held[j] = positions.x[w], held[j + 1] = positions.y[w], held[j + 2] = positions.z[w];
  }
  for (;;) {
    bool converged = true;
    for (std::size_t l = 0; l < region_count; ++l) {
      const std::size_t r = region(l);
      converged = converged && (!scratch.active[r] || relative_error(scratch.target[r], scratch.volume[r]) <= stop);
    }
    if (converged) break;
    if (result.iterations >= corrector.options.max_iterations) break;  // the caller judges against the tolerance
    jacobian();
    for (std::size_t l = 0; l < region_count; ++l)
      solve.rhs[static_cast<Eigen::Index>(l)] = scratch.active[region(l)] ? scratch.target[region(l)] - scratch.volume[region(l)] : 0;
    solve_multipliers(false);
    for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
      const auto v = static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)]);
      if (!(gamma[v] > 0)) continue;
      double dx = 0, dy = 0, dz = 0;
      for (auto k = corrector.run_begin[static_cast<std::size_t>(run)]; k < run_end(run); ++k) {
        const auto i = static_cast<std::size_t>(k);
        const double l = solve.lambda[static_cast<Eigen::Index>(local(k))];
        dx += l * scratch.dx[i], dy += l * scratch.dy[i], dz += l * scratch.dz[i];
      }
      const std::size_t j = 3 * static_cast<std::size_t>(run - group.vertex_begin);
      held[j] += dx, held[j + 1] += dy, held[j + 2] += dz;
      step_records(v, dx, dy, dz);
    }
    corrector.pack_centroids(group.centroids, scratch.packed);
    gather_full();
    ++result.iterations;
  }
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
    const auto v = static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)]);
    if (!(gamma[v] > 0)) continue;
    const auto w = static_cast<std::size_t>(corrector.vertex_of[v]);
    const std::size_t j = 3 * static_cast<std::size_t>(run - group.vertex_begin);
    positions.x[w] = held[j], positions.y[w] = held[j + 1], positions.z[w] = held[j + 2];
  }
}

/// J_rs = Σ ∇V_r · D_s / 6 over every pair of slots of one vertex, into solve.matrix. A vertex of one
/// region (most of them) adds to a diagonal element, which stays in a register while the vertices
/// that follow add to the same one: each element sees the same additions in the same order as
/// element-by-element accumulation, so the matrix is the same bit for bit.
void GroupSolver::jacobian() {
  solve.matrix.setZero();
  double* m = solve.matrix.data();
  const auto rows = static_cast<std::size_t>(solve.matrix.rows());
  const auto term = [&](std::size_t a, std::size_t b) {
    return (scratch.gx[a] * scratch.dx[b] + scratch.gy[a] * scratch.dy[b] + scratch.gz[a] * scratch.dz[b]) * sixth;
  };
  std::size_t held = std::numeric_limits<std::size_t>::max();
  double acc = 0;
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
    const auto begin = corrector.run_begin[static_cast<std::size_t>(run)], end = run_end(run);
    if (end - begin == 1) {
      const auto a = static_cast<std::size_t>(begin);
      const std::size_t at = local(begin) * (rows + 1);
      if (at != held) {
        if (held != std::numeric_limits<std::size_t>::max()) m[held] = acc;
        held = at, acc = m[at];
      }
      acc += term(a, a);
      continue;
    }
    if (held != std::numeric_limits<std::size_t>::max()) m[held] = acc, held = std::numeric_limits<std::size_t>::max();
    for (auto k = begin; k < end; ++k)
      for (auto l = begin; l < end; ++l) m[local(k) + rows * local(l)] += term(static_cast<std::size_t>(k), static_cast<std::size_t>(l));
  }
  if (held != std::numeric_limits<std::size_t>::max()) m[held] = acc;
}

/// Scales the group's displacement back when some vertex moved further than its bound.
void GroupSolver::limit_step() {
  double scale = 1;
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
    const auto v = static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)]);
    const double u = std::sqrt(u_squared(v));
    if (u > corrector.bound[v]) scale = std::min(scale, corrector.bound[v] / u);
  }
  if (!(scale < 1)) return;
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
    const auto v = static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)]);
    const double* u = scratch.u + record * v;
    move(v, (scale - 1) * u[0], (scale - 1) * u[1], (scale - 1) * u[2]);
  }
  corrector.pack_centroids(group.centroids, scratch.packed);
  corrector.gather3(group, scratch.packed, scratch.gx.data(), scratch.gy.data(), scratch.gz.data());
  measure(-1);
  ++result.iterations;
  for (std::size_t l = 0; l < region_count; ++l)
    if (scratch.active[region(l)]) result.status[region(l)] = Status::step_limited;
}

/// Σ |u_i|²/γ_i over the group's moved vertices.
double GroupSolver::norm_sq() const {
  double sum = 0;
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run) {
    const auto v = static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)]);
    if (gamma[v] > 0) sum += (u_squared(v)) / gamma[v];
  }
  return sum;
}

void VolumeCorrector::Impl::pack_centroids(const std::vector<std::int32_t>& ids, double* packed) const {
  for (const auto c : ids) {
    const auto begin = centroid_offsets[static_cast<std::size_t>(c)], end = centroid_offsets[static_cast<std::size_t>(c) + 1];
    double x = 0, y = 0, z = 0;
    for (auto e = begin; e < end; ++e) {
      const double* q = packed + record * static_cast<std::size_t>(centroid_members[static_cast<std::size_t>(e)]);
      x += q[0], y += q[1], z += q[2];
    }
    const double inv = 1.0 / static_cast<double>(end - begin);
    double* q = packed + record * (vertex_count + static_cast<std::size_t>(c));
    put_record(q, x * inv, y * inv, z * inv);
  }
}

void VolumeCorrector::Impl::gather3(const Group& g, const double* packed, double* gx, double* gy, double* gz) const {
  if (gather_fans(rows.data(), slot_rows.data(), g.slot_begin, g.slot_end, packed, gx, gy, gz)) return;
  for (auto k = g.slot_begin; k < g.slot_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    double x = 0, y = 0, z = 0;
    for (auto row = slot_rows[i]; row < slot_rows[i + 1]; ++row)
      row_cross3(rows.data() + static_cast<std::size_t>(row) * row_length, packed, x, y, z);
    gx[i] = x, gy[i] = y, gz[i] = z;
  }
}

void VolumeCorrector::Impl::gather1(const Group& g, const double* packed, int axis, double* ga) const {
  const double* ab = packed + pair_offset[static_cast<std::size_t>(axis)];
  for (auto k = g.slot_begin; k < g.slot_end; ++k) {
    const auto i = static_cast<std::size_t>(k);
    double sum = 0;
    for (auto row = slot_rows[i]; row < slot_rows[i + 1]; ++row)
      sum += row_cross(rows.data() + static_cast<std::size_t>(row) * row_length, ab);
    ga[i] = sum;
  }
}

void VolumeCorrector::Impl::push_back3(const Group& g, double* gx, double* gy, double* gz) const {
  for (auto e = g.push_begin; e < g.push_end; ++e) {
    const Push& push = pushes[static_cast<std::size_t>(e)];
    const auto t = static_cast<std::size_t>(push.target), s = static_cast<std::size_t>(push.source);
    gx[t] += push.weight * gx[s];
    gy[t] += push.weight * gy[s];
    gz[t] += push.weight * gz[s];
  }
}

void VolumeCorrector::Impl::push_back1(const Group& g, double* ga) const {
  for (auto e = g.push_begin; e < g.push_end; ++e) {
    const Push& push = pushes[static_cast<std::size_t>(e)];
    ga[static_cast<std::size_t>(push.target)] += push.weight * ga[static_cast<std::size_t>(push.source)];
  }
}

bool VolumeCorrector::Impl::pack_frame(const CorrectionFrame& frame, Scratch& s, CorrectionResult& result) const {
  const auto& o = frame.origin;
  double check = pack_vertices(*frame.positions, o, s.packed);
  for (std::size_t a = 0; a < frame.anchors.size(); ++a) {
    double* q = s.packed + record * (layout.anchor_begin() + a);
    put_record(q, frame.anchors[a][0] - o[0], frame.anchors[a][1] - o[1], frame.anchors[a][2] - o[2]);
    check += q[0] + q[1] + q[2];
  }
  if (!std::isfinite(check)) {
    std::fill(result.status.begin(), result.status.end(), Status::non_finite);
    std::fill(result.volume_before.begin(), result.volume_before.end(), nan);
    std::fill(result.target.begin(), result.target.end(), nan);
    std::fill(result.volume_after.begin(), result.volume_after.end(), nan);
    if (frame.displacement) frame.displacement->assign(vertex_count, 0.0);
    return false;
  }
  for (const Group& g : groups) pack_centroids(g.centroids, s.packed);
  return true;
}

namespace corrector_detail {

void GroupSolver::start(bool gather_all) {
  const std::size_t gi = index();
  const bool fused = group.fused;
  if (!fused || scratch.dirty[gi]) {
    std::memset(scratch.u + record * static_cast<std::size_t>(group.vertex_begin), 0,
                record * static_cast<std::size_t>(group.vertex_end - group.vertex_begin) * sizeof(double));
    scratch.dirty[gi] = !fused;
  }
  scratch.step[gi] = 0;
  scratch.pending[gi] = fused;
  if (fused) {
    fused_gather(corrector.options.measure_efficiency);
  } else if (gather_all) {
    gather_full();
  } else {
    corrector.gather1(group, scratch.packed, 0, scratch.gx.data());
    measure(0);
    corrector.push_back1(group, scratch.gx.data());
  }
}

bool GroupSolver::set_targets() {
  // Every region of the group that can move is solved for as soon as one of them is off its
  // target (a region at its target keeps it while its neighbours move the shared vertices).
  bool off_target = false;
  for (const auto r32 : group.regions) {
    const auto r = static_cast<std::size_t>(r32);
    result.volume_before[r] = scratch.volume[r];
    const double rest = frame.targets.empty() ? scratch.volume[r] : frame.targets[r], strength = frame.strength.empty() ? 1.0 : frame.strength[r];
    scratch.target[r] = strength == 1.0 ? rest : scratch.volume[r] + strength * (rest - scratch.volume[r]);
    result.target[r] = scratch.target[r];
    scratch.delta[r] = scratch.target[r] - scratch.volume[r];
    if (corrector.gamma_zero[r]) result.status[r] = Status::gamma_zero;
    off_target = off_target || (!corrector.gamma_zero[r] && std::isfinite(scratch.target[r]) &&
                                !at_target(scratch.target[r], scratch.volume[r]));
  }
  return off_target;
}

bool GroupSolver::select_active(bool off_target, bool& held) {
  bool any = false;
  held = false;
  for (const auto r32 : group.regions) {
    const auto r = static_cast<std::size_t>(r32);
    const bool still = group.regions.size() > 1 && std::isfinite(scratch.target[r]) &&
                       relative_error(scratch.target[r], scratch.volume[r]) <= corrector.options.tolerance;
    scratch.active[r] = off_target && !corrector.gamma_zero[r] && std::isfinite(scratch.target[r]) && !still;
    scratch.held[r] = still;
    if (still) scratch.delta[r] = 0;
    any = any || scratch.active[r];
    held = held || still;
  }
  return any;
}

void GroupSolver::hold_still(const double*& frame_gamma) {
  if (frame_gamma != scratch.frame_gamma.data()) {
    std::copy(corrector.gamma.begin(), corrector.gamma.end(), scratch.frame_gamma.begin());
    frame_gamma = scratch.frame_gamma.data();
  }
  for (auto run = group.vertex_begin; run < group.vertex_end; ++run)
    for (auto k = corrector.run_begin[static_cast<std::size_t>(run)]; k < run_end(run); ++k)
      if (scratch.held[static_cast<std::size_t>(corrector.slot_region[static_cast<std::size_t>(k)])])
        scratch.frame_gamma[static_cast<std::size_t>(corrector.run_vertex[static_cast<std::size_t>(run)])] = 0;
  gamma = frame_gamma;
}

void GroupSolver::solve_active(bool gather_all, double& norm_sq_sum, double& optimal_sq_sum) {
  const bool fused = group.fused;
  const bool gram_split = group.axes && corrector.options.axes_split == AxesSplit::gram;
  const double optimal = fused ? (corrector.options.measure_efficiency ? fused_optimum() : 0.0)
                         : gather_all && (corrector.options.measure_efficiency || gram_split) ? optimum() : 0.0;
  if (fused) fused_cubic();
  else if (group.axes) axes();
  else if (group.regions.size() == 1) cubic();
  else newton(corrector.method[static_cast<std::size_t>(group.regions.front())] == Method::normal);
  const bool scaled = !fused || fused_limited;
  if (fused && scaled) {
    settle_pending();
    scratch.dirty[index()] = 1;
  }
  if (corrector.options.max_step > 0 && scaled) limit_step();
  for (const auto r32 : group.regions) {
    const auto r = static_cast<std::size_t>(r32);
    if (scratch.active[r] && result.status[r] == Status::ok &&
        !(relative_error(scratch.target[r], scratch.volume[r]) <= corrector.options.tolerance))
      result.status[r] = Status::not_converged;
  }
  if (optimal > 0 && corrector.options.measure_efficiency) {
    norm_sq_sum += scaled ? norm_sq() : fused_norm;
    optimal_sq_sum += optimal;
  }
}

} // namespace corrector_detail

void VolumeCorrector::correct(const CorrectionFrame& frame, Scratch& s, CorrectionResult& result) const {
  const Impl& m = *impl_;
  const std::size_t N = m.vertex_count, R = m.region_count;
  Positions& p = *frame.positions;
  assert(p.size() == N && (frame.targets.size() == R || (frame.measure_only && frame.targets.empty())) && frame.anchors.size() == m.layout.anchor_component.size());
  result.status.assign(R, Status::ok);
  result.target.resize(R);
  result.volume_before.resize(R);
  result.volume_after.resize(R);
  result.iterations = 0;
  result.max_displacement = 0;
  result.efficiency = nan;
  result.optimal_max_displacement = 0;
  if (!m.pack_frame(frame, s, result)) return;
  const double* gamma = m.gamma.data();
  if (!frame.gamma.empty()) {
    assert(frame.gamma.size() == N);
    for (std::size_t v = 0; v < N; ++v) s.frame_gamma[v] = frame.gamma[static_cast<std::size_t>(m.vertex_of[v])];
    gamma = s.frame_gamma.data();
  }

  double norm_sq = 0, optimal_sq = 0;
  for (std::size_t gi = 0; gi < m.groups.size(); ++gi) {
    const Group& g = m.groups[gi];
    GroupSolver solver{m, g, s, s.solves[gi], frame, result, p, g.regions.size(), false, gamma};
    const bool full = !g.axes || m.options.axes_split == AxesSplit::gram || m.options.measure_efficiency;
    solver.start(full);
    bool off_target = solver.set_targets();
    if (frame.measure_only) off_target = false;
    bool held = false;
    const bool any = solver.select_active(off_target, held);
    if (any && held) solver.hold_still(gamma);
    if (any) solver.solve_active(full, norm_sq, optimal_sq);
    for (const auto r32 : g.regions) result.volume_after[static_cast<std::size_t>(r32)] = s.volume[static_cast<std::size_t>(r32)];
  }
  if (frame.displacement) frame.displacement->resize(N);
  result.max_displacement = std::sqrt(m.apply_pending(p, s, frame.displacement));
  if (optimal_sq > 0) result.efficiency = std::sqrt(norm_sq / optimal_sq);
}

} // namespace volskin
