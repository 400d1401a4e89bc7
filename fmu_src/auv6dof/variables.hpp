// The AUV6DOF variable table: its layout (the value references, one enum in table order, as
// fmicore/table_builder.hpp describes) and the table built on that layout. Adding a variable means
// adding its block here at its place and adding the variable in build() (variables.cpp) at the
// same place.
#pragma once

#include "../fmicore/table_builder.hpp"

namespace auv6dof {
namespace vr {

enum : unsigned {
    // inputs
    FMICORE_BLOCK(tau, 6),     // tau.X .. tau.N
    current_speed,
    current_direction,
    // outputs
    FMICORE_BLOCK(eta, 6),     // eta.x .. eta.psi
    FMICORE_BLOCK(nu, 6),      // nu.u .. nu.r
    FMICORE_BLOCK(nu_dot, 6),  // nu_dot.u .. nu_dot.r
    // parameters
    FMICORE_BLOCK(eta0, 6),
    FMICORE_BLOCK(nu0, 6),
    m,
    W,
    B,
    FMICORE_BLOCK(r_g, 3),
    FMICORE_BLOCK(r_b, 3),
    FMICORE_BLOCK(I_o, 9),     // I_o[i,j], row-major
    FMICORE_BLOCK(M_A, 36),    // M_A[i,j], row-major
    FMICORE_BLOCK(D_0, 6),
    FMICORE_BLOCK(D_U, 6),
    FMICORE_BLOCK(D_Q, 6),
    h_max,
    n_real,                    // the Reals end here; the Booleans follow
    munk = n_real,
    n_variables,               // the size of the table
    time = n_variables,        // FMI 3.0's independent variable, not in the table
};

}  // namespace vr

/// The table (built once, on first use).
const fmicore::ModelInfo& table();

}  // namespace auv6dof
