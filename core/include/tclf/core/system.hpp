#pragma once
// Input-affine system ẋ = f(x) + g(x) u (1). A system type is a small value type with
// `static constexpr int N` (state dimension), `static constexpr int M` (input dimension) and the
// two maps f and g. Everything in core/ is generic over such types.
#include <concepts>

#include "tclf/core/types.hpp"

namespace tclf {

template <class S>
concept InputAffineSystem = requires(const S& s, const Vec<S::N>& x) {
  requires S::N >
  0 && S::M > 0;
  { s.f(x) } -> std::same_as<Vec<S::N>>;
  { s.g(x) } -> std::same_as<Mat<S::N, S::M>>;
};

// ẋ = f(x) + g(x) u (1).
template <InputAffineSystem S>
[[nodiscard]] Vec<S::N> state_derivative(const S& sys, const Vec<S::N>& x, const Vec<S::M>& u) {
  return sys.f(x) + sys.g(x) * u;
}

}  // namespace tclf
