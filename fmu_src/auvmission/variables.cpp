#include "variables.hpp"

#include <string>

#include "../fmicore/slave.hpp"
#include "../mission/mission.hpp"

#ifndef AUV6DOF_VERSION
#define AUV6DOF_VERSION "0.0.0"
#endif

namespace auvmission {
namespace {

// The model version (modelDescription.xml's `version`): raise it whenever the same parameters and
// times give other outputs, and only then (the GUID names the interface). The outputs are pinned
// to cosim.trajectories and cosim.current (tests/models/test_mission_fmu.py).
constexpr const char* kModelVersion = "1";

using fmicore::si_unit;

const char* const kEta6[6] = {"x", "y", "z", "phi", "theta", "psi"};

fmicore::ModelInfo build() {
    fmicore::ModelInfo info = fmicore::project_model(
        "AUVMission",
        "The mission of a scenario: the reference path eta_d, eta_d_dot, eta_d_ddot (triangle, rectangle, comb or "
        "3-D path at constant speed, rounded or sharp corners) and the ocean current (the paper's, constant or "
        "none), evaluated analytically at each communication point",
        kModelVersion, AUV6DOF_VERSION);
    info.units = {si_unit("m", 0, 1, 0, 0),      si_unit("rad", 0, 0, 0, 1),    si_unit("m/s", 0, 1, -1, 0),
                  si_unit("rad/s", 0, 0, -1, 1), si_unit("m/s2", 0, 1, -2, 0),  si_unit("rad/s2", 0, 0, -2, 1),
                  si_unit("s", 0, 0, 1, 0)};
    fmicore::show_rad_in_degrees(info.units);

    fmicore::TableBuilder b(info);
    const auto outputs = [&](unsigned first, const char* prefix, const char* lin, const char* ang,
                             const std::string& what) {
        for (int i = 0; i < 6; ++i)
            b.output(first + i, std::string(prefix) + "." + kEta6[i], i < 3 ? lin : ang, what + ", " + kEta6[i]);
    };
    outputs(vr::eta_d, "eta_d", "m", "rad", "reference pose eta_d in {n} (roll and pitch 0, psi_d continuous)");
    outputs(vr::eta_d_dot, "eta_d_dot", "m/s", "rad/s", "reference velocity d(eta_d)/dt");
    outputs(vr::eta_d_ddot, "eta_d_ddot", "m/s2", "rad/s2", "reference acceleration d2(eta_d)/dt2");
    b.output(vr::current_speed, "current.speed", "m/s", "ocean current speed V_c (the plant's input)");
    b.output(vr::current_direction, "current.direction", "rad",
             "ocean current direction beta_c: where the water flows towards, clockwise from north (the plant's input)")
        .display_unit = "deg";

    // declared bounds: what cosim.trajectories / cosim.current refuse outside them (a length is
    // > 0 and at most mission::kMaxExtent, a count >= 1, the current's mean speed within 0 and
    // mission::kMaxCurrentKn); where the check needs more (> 0, a geometry that fits) min/max
    // cannot say it and the description does
    const auto length = [&](unsigned ref, const std::string& name, const std::string& d, double start) {
        fmicore::Variable& v = b.param(ref, name, "m", d, start);
        v.min = 0.0;
        v.max = mission::kMaxExtent;
    };
    const mission::PathOptions p;
    b.string_param(vr::kind, "trajectory.kind", "path: triangle, rectangle, comb or 3d", "triangle");
    b.string_param(vr::corners, "trajectory.corners", "corners: rounded (circular arcs of trajectory.radius) or sharp",
                   "rounded");
    length(vr::radius, "trajectory.radius", "corner arc radius (> 0)", p.radius);
    fmicore::Variable& speed = b.param(vr::speed, "trajectory.speed", "m/s", "speed along the path (> 0; default 4 kn)",
                                       p.speed);
    speed.min = 0.0;
    speed.max = mission::kMaxExtent;
    b.int_param(vr::laps, "trajectory.laps", "laps (0 = the kind's default: 2, the comb 1)", static_cast<long>(p.laps))
        .min = 0.0;
    length(vr::depth, "trajectory.depth", "depth of the path (the shallow depth of the 3d path; >= 0)", p.depth);
    length(vr::side, "trajectory.geometry.side", "triangle: side length (> 0)", p.side);
    length(vr::length, "trajectory.geometry.length", "rectangle, 3d: north-south side (> 0)", p.length);
    length(vr::width, "trajectory.geometry.width", "rectangle, 3d: east-west side (> 0)", p.width);
    b.int_param(vr::legs, "trajectory.geometry.legs", "comb: number of parallel legs (>= 1)", static_cast<long>(p.legs))
        .min = 1.0;
    length(vr::leg_length, "trajectory.geometry.leg_length", "comb: length of each leg (> 0)", p.leg_length);
    length(vr::spacing, "trajectory.geometry.spacing", "comb: distance between neighbouring legs (> 0)", p.spacing);
    length(vr::depth_max, "trajectory.geometry.depth_max", "3d: depth of the deep side (>= 0)", p.depth_max);
    length(vr::vertical_radius, "trajectory.geometry.vertical_radius",
           "3d: radius of the vertical arcs of a depth change (rounded corners; > 0)", p.vertical_radius);
    const mission::CurrentOptions c;
    b.string_param(vr::model, "current.model", "current: paper (sinusoidal), constant or none", "paper");
    fmicore::Variable& speed_kn = b.param(vr::speed_kn, "current.speed_kn", "", "paper, constant: mean speed [kn] (>= 0)",
                                          c.speed_kn);
    speed_kn.min = 0.0;
    speed_kn.max = mission::kMaxCurrentKn;
    b.param(vr::speed_amplitude_kn, "current.speed_amplitude_kn", "", "paper: speed amplitude [kn] (|amplitude| <= speed_kn)",
            c.speed_amplitude_kn);
    b.param(vr::speed_frequency, "current.speed_frequency", "rad/s", "paper: angular frequency of the speed variation",
            c.speed_frequency);
    b.param(vr::direction_deg, "current.direction_deg", "",
            "paper, constant: mean direction the water flows towards, clockwise from north [deg]", c.direction_deg);
    b.param(vr::direction_amplitude_deg, "current.direction_amplitude_deg", "", "paper: direction amplitude [deg]",
            c.direction_amplitude_deg);
    b.param(vr::direction_frequency, "current.direction_frequency", "rad/s", "paper: angular frequency of the direction",
            c.direction_frequency);
    b.finish(vr::n_variables);
    return info;
}

}  // namespace

const fmicore::ModelInfo& table() {
    static const fmicore::ModelInfo info = build();
    return info;
}

}  // namespace auvmission

// the binding's table, for the core and the build-time tools
const fmicore::ModelInfo& fmicore::model_info() { return auvmission::table(); }
