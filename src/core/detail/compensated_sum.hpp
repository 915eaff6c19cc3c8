#pragma once
// Neumaier's improved Kahan summation, for volumes accumulated over many faces.
#include <cmath>

namespace volskin::detail {

struct CompensatedSum {
  double sum = 0, compensation = 0;
  void add(double v) {
    // The larger of sum and v first: selects, not a data-dependent branch (the same operations).
    const double t = sum + v;
    const bool sum_larger = std::abs(sum) >= std::abs(v);
    const double large = sum_larger ? sum : v, small = sum_larger ? v : sum;
    compensation += (large - t) + small;
    sum = t;
  }
  double value() const { return sum + compensation; }
};

} // namespace volskin::detail
