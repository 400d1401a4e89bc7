// The AUVMission variable table: its layout (the value references, one enum in table order, as
// fmicore/table_builder.hpp describes) and the table built on that layout (variables.cpp, in the
// same order). Parameter names are the scenario file's keys (trajectory.*, trajectory.geometry.*,
// current.*).
#pragma once

#include "../fmicore/table_builder.hpp"

namespace auvmission {
namespace vr {

enum : unsigned {
    // outputs
    FMICORE_BLOCK(eta_d, 6),       // eta_d.x .. eta_d.psi
    FMICORE_BLOCK(eta_d_dot, 6),
    FMICORE_BLOCK(eta_d_ddot, 6),
    current_speed,
    current_direction,
    // parameters: [trajectory]
    kind,                          // String
    corners,                       // String
    radius,
    speed,
    laps,                          // Int32
    depth,
    // [trajectory.geometry]
    side,
    length,
    width,
    legs,                          // Int32
    leg_length,
    spacing,
    depth_max,
    vertical_radius,
    // [current]
    model,                         // String
    speed_kn,
    speed_amplitude_kn,
    speed_frequency,
    direction_deg,
    direction_amplitude_deg,
    direction_frequency,
    n_variables,                   // the size of the table
    time = n_variables,            // FMI 3.0's independent variable, not in the table
};

}  // namespace vr

/// The table (built once, on first use).
const fmicore::ModelInfo& table();

}  // namespace auvmission
