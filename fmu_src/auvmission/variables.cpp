#include "variables.hpp"

#include "../fmicore/slave.hpp"

#include <string>

#include "../fmicore/table_builder.hpp"
#include "../mission/mission.hpp"

#ifndef AUV6DOF_VERSION
#define AUV6DOF_VERSION "0.0.0"
#endif

namespace auvmission {
namespace {

using fmicore::Type;
using fmicore::Variability;

const char* const kEta6[6] = {"x", "y", "z", "phi", "theta", "psi"};

struct Built {
    fmicore::ModelInfo info;
    Refs refs{};
};

Built build() {
    Built out;
    fmicore::ModelInfo& info = out.info;
    Refs& r = out.refs;
    info = fmicore::project_model("AUVMission",
        "The mission of a scenario: the reference path eta_d, eta_d_dot, eta_d_ddot (triangle, rectangle, comb or "
        "3-D path at constant speed, rounded or sharp corners) and the ocean current (the paper's, constant or "
        "none), evaluated analytically at each communication point", AUV6DOF_VERSION);
    using fmicore::si_unit;
    info.units = {si_unit("m", 0, 1, 0, 0),      si_unit("rad", 0, 0, 0, 1),   si_unit("m/s", 0, 1, -1, 0),
                  si_unit("rad/s", 0, 0, -1, 1), si_unit("m/s2", 0, 1, -2, 0), si_unit("rad/s2", 0, 0, -2, 1), si_unit("s", 0, 0, 1, 0)};
    fmicore::show_rad_in_degrees(info.units);

    fmicore::TableBuilder b(info);
    const auto outputs = [&](const char* prefix, const char* lin, const char* ang, const std::string& what) {
        unsigned first = 0;
        for (int i = 0; i < 6; ++i) {
            const unsigned vr = b.output(std::string(prefix) + "." + kEta6[i], Type::Float64, Variability::continuous,
                                         i < 3 ? lin : ang, what + ", " + kEta6[i]);
            if (i == 0) first = vr;
        }
        return first;
    };
    r.eta_d = outputs("eta_d", "m", "rad", "reference pose eta_d in {n} (roll and pitch 0, psi_d continuous)");
    r.eta_d_dot = outputs("eta_d_dot", "m/s", "rad/s", "reference velocity d(eta_d)/dt");
    r.eta_d_ddot = outputs("eta_d_ddot", "m/s2", "rad/s2", "reference acceleration d2(eta_d)/dt2");
    r.current_speed = b.output("current.speed", Type::Float64, Variability::continuous, "m/s",
                               "ocean current speed V_c (the plant's input)");
    r.current_direction = b.output("current.direction", Type::Float64, Variability::continuous, "rad",
                                   "ocean current direction beta_c: where the water flows towards, clockwise from north "
                                   "(the plant's input)");
    b.last().display_unit = "deg";

    const mission::PathOptions p;
    r.kind = b.string_param("trajectory.kind", "path: triangle, rectangle, comb or 3d", "triangle");
    r.corners = b.string_param("trajectory.corners", "corners: rounded (circular arcs of trajectory.radius) or sharp",
                               "rounded");
    r.radius = b.param("trajectory.radius", "m", "corner arc radius (> 0)", p.radius);
    r.speed = b.param("trajectory.speed", "m/s", "speed along the path (> 0; default 4 kn)", p.speed);
    r.laps = b.int_param("trajectory.laps", "laps (0 = the kind's default: 2, the comb 1)", static_cast<long>(p.laps));
    r.depth = b.param("trajectory.depth", "m", "depth of the path (the shallow depth of the 3d path; >= 0)", p.depth);
    r.side = b.param("trajectory.geometry.side", "m", "triangle: side length", p.side);
    r.length = b.param("trajectory.geometry.length", "m", "rectangle, 3d: north-south side", p.length);
    r.width = b.param("trajectory.geometry.width", "m", "rectangle, 3d: east-west side", p.width);
    r.legs = b.int_param("trajectory.geometry.legs", "comb: number of parallel legs", static_cast<long>(p.legs));
    r.leg_length = b.param("trajectory.geometry.leg_length", "m", "comb: length of each leg", p.leg_length);
    r.spacing = b.param("trajectory.geometry.spacing", "m", "comb: distance between neighbouring legs", p.spacing);
    r.depth_max = b.param("trajectory.geometry.depth_max", "m", "3d: depth of the deep side", p.depth_max);
    r.vertical_radius = b.param("trajectory.geometry.vertical_radius", "m",
                                "3d: radius of the vertical arcs of a depth change (rounded corners)", p.vertical_radius);
    const mission::CurrentOptions c;
    r.model = b.string_param("current.model", "current: paper (sinusoidal), constant or none", "paper");
    r.speed_kn = b.param("current.speed_kn", "", "paper, constant: mean speed [kn] (>= 0)", c.speed_kn);
    r.speed_amplitude_kn = b.param("current.speed_amplitude_kn", "", "paper: speed amplitude [kn] (|amplitude| <= speed_kn)",
                                   c.speed_amplitude_kn);
    r.speed_frequency = b.param("current.speed_frequency", "rad/s", "paper: angular frequency of the speed variation",
                                c.speed_frequency);
    r.direction_deg = b.param("current.direction_deg", "",
                              "paper, constant: mean direction the water flows towards, clockwise from north [deg]",
                              c.direction_deg);
    r.direction_amplitude_deg = b.param("current.direction_amplitude_deg", "", "paper: direction amplitude [deg]",
                                        c.direction_amplitude_deg);
    r.direction_frequency = b.param("current.direction_frequency", "rad/s",
                                    "paper: angular frequency of the direction", c.direction_frequency);
    b.finish();
    return out;
}

const Built& built() {
    static const Built b = build();
    return b;
}

}  // namespace

const fmicore::ModelInfo& table() { return built().info; }
const Refs& refs() { return built().refs; }

}  // namespace auvmission

// the table is what the FMU binary and the build-time tools know of the model
namespace fmicore {

const ModelInfo& model_info() { return auvmission::table(); }

}  // namespace fmicore
