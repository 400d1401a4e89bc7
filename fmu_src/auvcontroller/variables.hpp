// The AUVController variable table: its layout (the value references, one enum in table order, as
// fmicore/table_builder.hpp describes) and the table built on that layout (variables.cpp, in the
// same order).
#pragma once

#include "../fmicore/table_builder.hpp"

namespace auvcontroller {
namespace vr {

enum : unsigned {
    // inputs: the plant's outputs and the mission's reference
    FMICORE_BLOCK(eta, 6),         // eta.x .. eta.psi
    FMICORE_BLOCK(nu, 6),          // nu.u .. nu.r
    FMICORE_BLOCK(eta_d, 6),
    FMICORE_BLOCK(eta_d_dot, 6),
    FMICORE_BLOCK(eta_d_ddot, 6),
    // outputs
    FMICORE_BLOCK(tau, 6),         // tau.X .. tau.N
    FMICORE_BLOCK(tau_pd, 6),
    FMICORE_BLOCK(f_hat, 6),
    FMICORE_BLOCK(alpha, 6),
    FMICORE_BLOCK(s, 6),           // s.x .. s.psi
    s_norm,
    b_norm,
    FMICORE_BLOCK(w_norm, 6),
    n_rules,                       // Int32 outputs
    rules_added,
    projection_active,
    // parameters: the controller options
    kind,                          // String
    FMICORE_BLOCK(lam, 6),         // lam[1] .. lam[6]
    FMICORE_BLOCK(K_d, 36),        // K_d[i,j], row-major
    gamma_w,
    sigma,
    k_e,
    k_md,
    max_rules,                     // Int32
    FMICORE_BLOCK(F_max, 6),
    FMICORE_BLOCK(M, 6),
    rho,
    delta,
    robust,                        // String
    inputs,                        // String
    FMICORE_BLOCK(input_scale, 24),  // one per FNN input of the larger set (ctrl::kMaxInputs)
    initial_capacity,              // Int32
    n_variables,                   // the size of the table
    time = n_variables,            // FMI 3.0's independent variable, not in the table
};

}  // namespace vr

/// The table (built once, on first use).
const fmicore::ModelInfo& table();

}  // namespace auvcontroller
