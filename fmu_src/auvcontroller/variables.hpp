// The AUVController variable table (both FMI versions) and the value references the binding
// keeps; the references are the table's order (fmicore::TableBuilder), never numbered by hand.
#pragma once

#include "../fmicore/model_info.hpp"

namespace auvcontroller {

/// First value reference of each block (a block of n is vr .. vr + n - 1, in the order of the names).
struct Refs {
    // inputs: the plant's outputs and the mission's reference
    unsigned eta, nu, eta_d, eta_d_dot, eta_d_ddot;  // 6 each
    // outputs
    unsigned tau, tau_pd, f_hat, alpha, s;           // 6 each
    unsigned s_norm, b_norm, w_norm;                 // w_norm: 6
    unsigned n_rules, rules_added, projection_active;
    // parameters: the controller options
    unsigned kind, lam, K_d, gamma_w, sigma, k_e, k_md, max_rules, F_max, M, rho, delta, robust, inputs,
        input_scale, initial_capacity;              // lam, F_max, M: 6; K_d: 36 row-major; input_scale: 24
};

const fmicore::ModelInfo& table();
const Refs& refs();

}  // namespace auvcontroller
