#pragma once
// Neumaier's improved Kahan summation, for volumes accumulated over many faces.
#include <cmath>

namespace volskin::detail {

struct CompensatedSum {
  double sum = 0, compensation = 0;
  void add(double v) {
    const double t = sum + v;
    compensation += std::abs(sum) >= std::abs(v) ? (sum - t) + v : (v - t) + sum;
    sum = t;
  }
  double value() const { return sum + compensation; }
};

} // namespace volskin::detail
