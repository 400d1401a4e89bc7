// The AUV6DOF variable table: its layout (the value references, one enum in table order) and the
// table built on that layout.
//
// A value reference is the variable's index in the table. Each enumerator below is the first
// reference of its block; a block of n scalars reserves n references, and the next block starts
// where it ends, so the numbers follow from the order alone and nothing is numbered by hand.
// Adding a variable means adding its block here at its place and adding the variable in build()
// (variables.cpp) at the same place; the builder refuses any other order, and the build runs it
// (the modelDescription.xml tool), so a table that disagrees with this layout fails the build.
#pragma once

#include "../fmicore/model_info.hpp"

namespace auv6dof {
namespace vr {

// A block of `size` scalars named `name` .. `name + size - 1`.
#define AUV6DOF_BLOCK(name, size) name, name##_last_ = name + (size) - 1

enum : unsigned {
    // inputs
    AUV6DOF_BLOCK(tau, 6),     // tau.X .. tau.N
    current_speed,
    current_direction,
    // outputs
    AUV6DOF_BLOCK(eta, 6),     // eta.x .. eta.psi
    AUV6DOF_BLOCK(nu, 6),      // nu.u .. nu.r
    AUV6DOF_BLOCK(nu_dot, 6),  // nu_dot.u .. nu_dot.r
    // parameters
    AUV6DOF_BLOCK(eta0, 6),
    AUV6DOF_BLOCK(nu0, 6),
    m,
    W,
    B,
    AUV6DOF_BLOCK(r_g, 3),
    AUV6DOF_BLOCK(r_b, 3),
    AUV6DOF_BLOCK(I_o, 9),     // I_o[i,j], row-major
    AUV6DOF_BLOCK(M_A, 36),    // M_A[i,j], row-major
    AUV6DOF_BLOCK(D_0, 6),
    AUV6DOF_BLOCK(D_U, 6),
    AUV6DOF_BLOCK(D_Q, 6),
    h_max,
    n_real,                    // the Reals end here; the Booleans follow
    munk = n_real,
    n_variables,               // the size of the table
    time = n_variables,        // FMI 3.0's independent variable, not in the table
};

#undef AUV6DOF_BLOCK

}  // namespace vr

/// The table (built once, on first use).
const fmicore::ModelInfo& table();

}  // namespace auv6dof
