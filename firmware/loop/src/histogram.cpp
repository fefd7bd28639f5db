#include <algorithm>
#include <cmath>

#include "tclf/firmware/control_loop.hpp"

namespace tclf::firmware {

void DurationHistogram::add(std::int64_t duration_ns) {
  const std::int64_t d = std::max<std::int64_t>(duration_ns, 0);
  const std::int64_t bin = std::min<std::int64_t>(d / kBinNs, kBins);
  ++bins_[static_cast<std::size_t>(bin)];
  ++count_;
  max_ns_ = std::max(max_ns_, d);
  sum_ns_ += static_cast<double>(d);
}

std::int64_t DurationHistogram::quantile_ns(double quantile) const {
  if (count_ == 0) return 0;
  const double q = std::clamp(quantile, 0.0, 1.0);
  const auto target = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
  std::uint64_t seen = 0;
  for (int i = 0; i < kBins; ++i) {
    seen += bins_[static_cast<std::size_t>(i)];
    if (seen >= target && seen > 0) {
      return std::min<std::int64_t>((i + 1) * kBinNs, max_ns_);
    }
  }
  return max_ns_;
}

double DurationHistogram::mean_ns() const {
  return count_ == 0 ? 0.0 : sum_ns_ / static_cast<double>(count_);
}

}  // namespace tclf::firmware
