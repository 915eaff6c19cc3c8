#pragma once
// Disjoint sets with path halving; the representative of a set is its smallest element, so
// results do not depend on the order of unions.
#include <algorithm>
#include <cstddef>
#include <numeric>
#include <vector>

namespace volskin::detail {

class UnionFind {
public:
  explicit UnionFind(std::size_t n = 0) { reset(n); }
  /// n singletons again (the storage kept).
  void reset(std::size_t n) {
    parent_.resize(n);
    std::iota(parent_.begin(), parent_.end(), std::size_t{0});
  }
  std::size_t find(std::size_t i) {
    while (parent_[i] != i) i = parent_[i] = parent_[parent_[i]];
    return i;
  }
  void unite(std::size_t a, std::size_t b) {
    a = find(a), b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

private:
  std::vector<std::size_t> parent_;
};

} // namespace volskin::detail
