// The AUV6DOF variable table: value references (one place) and the table built from them.
// Real value references equal the variable's index in the table; the Boolean `munk` follows.
#pragma once

#include "../fmicore/model_info.hpp"

namespace auv6dof {
namespace vr {
constexpr unsigned tau = 0;          // tau.X .. tau.N (6)
constexpr unsigned current_speed = 6;
constexpr unsigned current_direction = 7;
constexpr unsigned eta = 8;          // eta.x .. eta.psi (6)
constexpr unsigned nu = 14;          // nu.u .. nu.r (6)
constexpr unsigned nu_dot = 20;      // nu_dot.u .. nu_dot.r (6)
constexpr unsigned eta0 = 26;        // (6)
constexpr unsigned nu0 = 32;         // (6)
constexpr unsigned m = 38;
constexpr unsigned W = 39;
constexpr unsigned B = 40;
constexpr unsigned r_g = 41;         // (3)
constexpr unsigned r_b = 44;         // (3)
constexpr unsigned I_o = 47;         // I_o[i,j], row-major (9)
constexpr unsigned M_A = 56;         // M_A[i,j], row-major (36)
constexpr unsigned D_0 = 92;         // (6)
constexpr unsigned D_U = 98;         // (6)
constexpr unsigned D_Q = 104;        // (6)
constexpr unsigned h_max = 110;
constexpr unsigned n_real = 111;
constexpr unsigned munk = 111;       // Boolean
constexpr unsigned time = 112;       // the independent variable (FMI 3.0 only; not in the table)
}  // namespace vr

/// The table (built once, on first use).
const fmicore::ModelInfo& table();

}  // namespace auv6dof
