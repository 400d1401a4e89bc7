#include "variables.hpp"

#include <string>

#include "../fmicore/limits.hpp"
#include "../fmicore/slave.hpp"
#include "../model/auv_model.hpp"

#ifndef AUV6DOF_VERSION
#define AUV6DOF_VERSION "0.0.0"
#endif

namespace auv6dof {
namespace {

// The model version: modelDescription.xml's `version` (FMI: the version of the FMU). It names
// the model's numbers: raise it whenever the same inputs and parameters give other outputs (the
// equations, the integrator, a default parameter value), and only then; the GUID names the
// interface. tests/fmu/test_fmu_model_version.py holds the outputs of each version's reference
// runs and fails when they change under the same version. (The toolchain's own version is in
// generationTool.)
constexpr const char* kModelVersion = "1";

using fmicore::ModelInfo;
using fmicore::Variable;
using fmicore::si_unit;

const char* const kDof6[6] = {"x", "y", "z", "phi", "theta", "psi"};
const char* const kNu6[6] = {"u", "v", "w", "p", "q", "r"};
const char* const kTau6[6] = {"X", "Y", "Z", "K", "M", "N"};
const char* const kXyz[3] = {"x", "y", "z"};

std::string idx(int i) { return std::to_string(i + 1); }

ModelInfo build() {
    ModelInfo info = fmicore::project_model(
        "AUV6DOF",
        "6-DOF AUV in Fossen form (NED, body-fixed nu, quaternion attitude, relative-velocity ocean current); "
        "default vehicle NPS AUV II (Healey & Lienard 1993)",
        kModelVersion, AUV6DOF_VERSION);
    info.units = {si_unit("N", 1, 1, -2, 0),       si_unit("N.m", 1, 2, -2, 0),    si_unit("m", 0, 1, 0, 0),
                  si_unit("rad", 0, 0, 0, 1),      si_unit("m/s", 0, 1, -1, 0),    si_unit("rad/s", 0, 0, -1, 1),
                  si_unit("m/s2", 0, 1, -2, 0),    si_unit("rad/s2", 0, 0, -2, 1), si_unit("kg", 1, 0, 0, 0),
                  si_unit("kg.m", 1, 1, 0, 0),     si_unit("kg.m2", 1, 2, 0, 0),   si_unit("kg/s", 1, 0, -1, 0),
                  si_unit("kg.m2/s", 1, 2, -1, 0), si_unit("kg/m", 1, -1, 0, 0),   si_unit("s", 0, 0, 1, 0)};
    fmicore::show_rad_in_degrees(info.units);

    const auv::Parameters p = auv::Parameters::nps_auv2();
    fmicore::TableBuilder b(info);
    const char* const tau_desc[6] = {"surge force X", "sway force Y", "heave force Z",
                                     "roll moment K", "pitch moment M", "yaw moment N"};
    for (int i = 0; i < 6; ++i)
        b.input(vr::tau + i, std::string("tau.") + kTau6[i], i < 3 ? "N" : "N.m",
                std::string(tau_desc[i]) + " in {b} (generalized force, held over the step)");
    b.input(vr::current_speed, "current.speed", "m/s", "ocean current speed V_c in {n} (horizontal, irrotational)");
    b.input(vr::current_direction, "current.direction", "rad",
            "ocean current direction beta_c: the direction the water flows towards, clockwise from north")
        .display_unit = "deg";

    const char* const eta_desc[6] = {"north position in {n}", "east position in {n}", "down position (depth) in {n}",
                                     "roll angle (ZYX Euler)", "pitch angle (ZYX Euler), in [-pi/2, pi/2]",
                                     "yaw angle (ZYX Euler), continuous: unwrapped, accumulates whole turns"};
    const char* const nu_desc[6] = {"surge velocity in {b}", "sway velocity in {b}", "heave velocity in {b}",
                                    "roll rate in {b}", "pitch rate in {b}", "yaw rate in {b}"};
    for (int i = 0; i < 6; ++i) {
        Variable& v = b.output(vr::eta + i, std::string("eta.") + kDof6[i], i < 3 ? "m" : "rad", eta_desc[i]);
        v.depends_on_all = false;
        v.initial_dependencies = {vr::eta0 + static_cast<unsigned>(i)};
    }
    for (int i = 0; i < 6; ++i) {
        Variable& v = b.output(vr::nu + i, std::string("nu.") + kNu6[i], i < 3 ? "m/s" : "rad/s", nu_desc[i]);
        v.depends_on_all = false;
        v.initial_dependencies = {vr::nu0 + static_cast<unsigned>(i)};
    }
    for (int i = 0; i < 6; ++i)
        b.output(vr::nu_dot + i, std::string("nu_dot.") + kNu6[i], i < 3 ? "m/s2" : "rad/s2",
                 std::string("time derivative of nu.") + kNu6[i] + " at the end of the step (inputs of the step)");
    for (int i = 0; i < 6; ++i)
        b.param(vr::eta0 + i, std::string("eta0.") + kDof6[i], i < 3 ? "m" : "rad",
                std::string("initial ") + eta_desc[i], 0.0);
    // declared bounds: what the binding's validation refuses outside (plant_slave.cpp); the
    // bound on m and eta0.theta is strict there (m > 0, |theta| < pi/2), which min/max cannot say
    info.variables[vr::eta0 + 4].min = -0.5 * auv::pi;
    info.variables[vr::eta0 + 4].max = 0.5 * auv::pi;
    for (int i = 0; i < 6; ++i)
        b.param(vr::nu0 + i, std::string("nu0.") + kNu6[i], i < 3 ? "m/s" : "rad/s",
                std::string("initial ") + nu_desc[i], 0.0);
    b.param(vr::m, "m", "kg", "vehicle mass", p.m).min = 0.0;
    b.param(vr::W, "W", "N", "weight W = m g", p.W).min = 0.0;
    b.param(vr::B, "B", "N", "buoyancy B = rho g V", p.B).min = 0.0;
    for (int i = 0; i < 3; ++i)
        b.param(vr::r_g + i, std::string("r_g.") + kXyz[i], "m",
                std::string("centre of gravity w.r.t. CO in {b}, ") + kXyz[i], p.r_g(i));
    for (int i = 0; i < 3; ++i)
        b.param(vr::r_b + i, std::string("r_b.") + kXyz[i], "m",
                std::string("centre of buoyancy w.r.t. CO in {b}, ") + kXyz[i], p.r_b(i));
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            Variable& v = b.param(vr::I_o + 3 * i + j, "I_o[" + idx(i) + "," + idx(j) + "]", "kg.m2",
                                  "inertia tensor about CO, entry (" + idx(i) + "," + idx(j) +
                                      ") (symmetric: set the mirror entry too)",
                                  p.I_o(i, j));
            if (i == j) v.min = 0.0;  // a moment of inertia
        }
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
            const int k = (i >= 3) + (j >= 3);
            b.param(vr::M_A + 6 * i + j, "M_A[" + idx(i) + "," + idx(j) + "]", k == 0 ? "kg" : k == 1 ? "kg.m" : "kg.m2",
                    "added mass matrix, entry (" + idx(i) + "," + idx(j) + ") (symmetric: set the mirror entry too)",
                    p.M_A(i, j));
        }
    for (int i = 0; i < 6; ++i)
        b.param(vr::D_0 + i, "D_0[" + idx(i) + "]", i < 3 ? "kg/s" : "kg.m2/s",
                "linear damping floor D_0 (>= 0), DOF " + idx(i), p.D_0(i))
            .min = 0.0;
    for (int i = 0; i < 6; ++i)
        b.param(vr::D_U + i, "D_U[" + idx(i) + "]", i < 3 ? "kg/m" : "kg.m",
                "speed-proportional damping (times |u_r|, >= 0), DOF " + idx(i), p.D_U(i))
            .min = 0.0;
    for (int i = 0; i < 6; ++i)
        b.param(vr::D_Q + i, "D_Q[" + idx(i) + "]", i < 3 ? "kg/m" : "kg.m2",
                "quadratic damping (times |nu_r,i|, >= 0), DOF " + idx(i), p.D_Q(i))
            .min = 0.0;
    Variable& h_max =
        b.param(vr::h_max, "h_max", "s", "largest RK4 sub-step (> 0); a step h takes ceil(h/h_max) sub-steps", p.h_max);
    h_max.min = fmicore::kMinSubstep;  // the step limits (fmicore/limits.hpp)
    h_max.max = fmicore::kMaxSubstep;
    b.bool_param(vr::munk, "munk", "keep the Munk moment pairs of C_A (false: zeroed as in MSS remus100.m)", p.munk);
    b.finish(vr::n_variables);
    return info;
}

}  // namespace

const fmicore::ModelInfo& table() {
    static const fmicore::ModelInfo info = build();
    return info;
}

}  // namespace auv6dof

// the binding's table, for the core and the build-time tools
const fmicore::ModelInfo& fmicore::model_info() { return auv6dof::table(); }
