// The AUVMission variable table (both FMI versions) and the value references the binding keeps;
// the references are the table's order (fmicore::TableBuilder), never numbered by hand. Parameter
// names are the scenario file's keys (trajectory.*, trajectory.geometry.*, current.*).
#pragma once

#include "../fmicore/model_info.hpp"

namespace auvmission {

struct Refs {
    // outputs
    unsigned eta_d, eta_d_dot, eta_d_ddot;  // 6 each
    unsigned current_speed, current_direction;
    // parameters: [trajectory]
    unsigned kind, corners, radius, speed, laps, depth;
    // [trajectory.geometry]
    unsigned side, length, width, legs, leg_length, spacing, depth_max, vertical_radius;
    // [current]
    unsigned model, speed_kn, speed_amplitude_kn, speed_frequency, direction_deg, direction_amplitude_deg,
        direction_frequency;
};

const fmicore::ModelInfo& table();
const Refs& refs();

}  // namespace auvmission
