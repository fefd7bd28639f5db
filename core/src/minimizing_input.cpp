#include "tclf/core/minimizing_input.hpp"

namespace tclf {

std::string_view to_string(SolverStatus status) {
  switch (status) {
    case SolverStatus::closed_form:
      return "closed_form";
    case SolverStatus::converged:
      return "converged";
    case SolverStatus::max_iterations:
      return "max_iterations";
    case SolverStatus::zero_gradient:
      return "zero_gradient";
  }
  return "unknown";
}

}  // namespace tclf
