#pragma once
// What the two SUNDIALS methods of PlantIntegrator share (plant_sim/integrator_cvodes.cpp,
// plant_sim/integrator_arkode.cpp): the error check of a SUNDIALS call, an owned SUNContext, and the constant
// Jacobian of the modal state equation (2 x 2 blocks per mode) written into a band matrix. Internal.
#include <sstream>
#include <stdexcept>

#include <sundials/sundials_context.h>
#include <sunmatrix/sunmatrix_band.h>

#include "plant_sim/integrator_method.hpp"

namespace hil::plant::detail {

inline void check(int flag, const char* what) {
  if (flag < 0) {
    std::ostringstream os;
    os << "plant_sim integrator: " << what << " failed with SUNDIALS flag " << flag;
    throw std::runtime_error(os.str());
  }
}

// A SUNContext (SUNDIALS 6.x: every object belongs to one), freed last by its owner.
class SundialsContext final {
 public:
  SundialsContext() { check(SUNContext_Create(nullptr, &context_), "SUNContext_Create"); }
  ~SundialsContext() {
    if (context_) SUNContext_Free(&context_);
  }
  SundialsContext(const SundialsContext&) = delete;
  SundialsContext& operator=(const SundialsContext&) = delete;
  SUNContext get() const { return context_; }

 private:
  SUNContext context_ = nullptr;
};

// The constant Jacobian of the modal state equation; the rows and columns past 2 n_dof stay zero.
inline void write_modal_band_jacobian(const PlantCore& core, SUNMatrix J) {
  SUNMatZero(J);
  for (int i = 0; i < core.n_dof; ++i) {
    SM_ELEMENT_B(J, 2 * i, 2 * i) = -core.c[i];
    SM_ELEMENT_B(J, 2 * i, 2 * i + 1) = -core.w2[i];
    SM_ELEMENT_B(J, 2 * i + 1, 2 * i) = 1.0;
  }
}

// Fast path: the Newton matrix I - gamma J written straight into its 2 x 2 blocks (the off-block band entries
// stay zero from construction), for the block-diagonal solver of plant_sim/fast_kernels.hpp; saves SUNDIALS'
// copy and scale-add of the whole band matrix at every setup. Rows past 2 n_dof (ARKODE's quadratures): 1.
inline void write_newton_blocks(const PlantCore& core, SUNMatrix A, double gamma, int n_rows) {
  for (int i = 0; i < core.n_dof; ++i) {
    SM_ELEMENT_B(A, 2 * i, 2 * i) = 1.0 + gamma * core.c[i];
    SM_ELEMENT_B(A, 2 * i, 2 * i + 1) = gamma * core.w2[i];
    SM_ELEMENT_B(A, 2 * i + 1, 2 * i) = -gamma;
    SM_ELEMENT_B(A, 2 * i + 1, 2 * i + 1) = 1.0;
  }
  for (int k = 2 * core.n_dof; k < n_rows; ++k) SM_ELEMENT_B(A, k, k) = 1.0;
}

}  // namespace hil::plant::detail
