#pragma once
// Fixed-size Eigen aliases used throughout core/. Dynamic-size Eigen types are not allowed here:
// they allocate on the heap.
#include <Eigen/Core>

namespace tclf {

template <int N>
using Vec = Eigen::Matrix<double, N, 1>;

template <int Rows, int Cols>
using Mat = Eigen::Matrix<double, Rows, Cols>;

}  // namespace tclf
