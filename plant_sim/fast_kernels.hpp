#pragma once
// fast_kernels: compiled replacements for the hot SUNDIALS kernels used by plant_sim's integrators.
//
// Why. Debian 12's libsundials (6.4.1) is built WITHOUT optimisation: its serial N_Vector and band kernels keep
// every loop variable on the stack (objdump of N_VLinearSum_Serial; callgrind counts about 21 instructions per
// element for z = a x + b y, and about 48 000 instructions for one band solve of the 307 x 307 tridiagonal
// system). On the 304-state tower those kernels were more than 85 % of the integration time. SUNDIALS lets an
// application supply its own vector operations and linear solvers through its public object interfaces, so:
//
//  - use_fast_serial_ops(v): overrides the operations table of a serial N_Vector (N_VNew_Serial) with
//    plain loops compiled with the project's flags (linear sum, scale, constants, products, WRMS norm, and the
//    fused linear combination / scale-add-multi that ARKODE's stage sums and CVODES' Nordsieck updates use).
//    Clones (made inside CVODES/ARKODE) copy the table, so call it on the template vector before creating the
//    integrator. Results are the same arithmetic as the serial kernels (summation order may differ in the last
//    bit of the norms).
//  - make_block_diagonal_solver(): a DIRECT SUNLinearSolver for matrices that are block diagonal with 2 x 2
//    blocks on the index pairs (2i, 2i+1) for i < n_blocks and 1 x 1 blocks on the rows after them, held in a
//    SUNBandMatrix with bandwidths >= 1 (the modal Newton matrix I - gamma J of plant_sim, with the quadrature
//    rows of the ARKODE state as 1 x 1 blocks). Setup inverts every block exactly (O(n)); solve multiplies.
//    Setup checks that the couplings between blocks are zero and fails (unrecoverably) otherwise, so it cannot
//    silently solve another matrix.
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>

namespace hil::plant {

void use_fast_serial_ops(N_Vector v);

// n_blocks 2 x 2 blocks on rows 0 .. 2 n_blocks - 1, then 1 x 1 blocks up to the length of y. nullptr if the
// allocation fails.
SUNLinearSolver make_block_diagonal_solver(N_Vector y, int n_blocks, SUNContext context);

}  // namespace hil::plant
