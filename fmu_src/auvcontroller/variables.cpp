#include "variables.hpp"

#include <string>

#include "../controller/fnn_controller.hpp"
#include "../fmicore/slave.hpp"

#ifndef AUV6DOF_VERSION
#define AUV6DOF_VERSION "0.0.0"
#endif

namespace auvcontroller {
namespace {

// The model version (modelDescription.xml's `version`): raise it whenever the same inputs and
// parameters give other outputs, and only then (the GUID names the interface). The outputs are
// pinned to the Python controllers bit for bit (tests/models/test_controller_fmu.py).
constexpr const char* kModelVersion = "1";

static_assert(vr::input_scale_last_ - vr::input_scale + 1 == ctrl::kMaxInputs, "one input_scale per FNN input");

using fmicore::Type;
using fmicore::si_unit;

const char* const kEta6[6] = {"x", "y", "z", "phi", "theta", "psi"};
const char* const kNu6[6] = {"u", "v", "w", "p", "q", "r"};
const char* const kTau6[6] = {"X", "Y", "Z", "K", "M", "N"};

std::string idx(int i) { return std::to_string(i + 1); }

fmicore::ModelInfo build() {
    fmicore::ModelInfo info = fmicore::project_model(
        "AUVController",
        "The paper's online self-constructing fuzzy-neural-network adaptive controller of a 6-DOF AUV "
        "(tau = f_hat + J^T K_d s + alpha) and its PD baseline (kind = pd); a sampled-data controller: "
        "each step samples the inputs at its start and holds tau over the step",
        kModelVersion, AUV6DOF_VERSION);
    info.units = {si_unit("N", 1, 1, -2, 0),     si_unit("N.m", 1, 2, -2, 0),    si_unit("m", 0, 1, 0, 0),
                  si_unit("rad", 0, 0, 0, 1),    si_unit("m/s", 0, 1, -1, 0),    si_unit("rad/s", 0, 0, -1, 1),
                  si_unit("m/s2", 0, 1, -2, 0),  si_unit("rad/s2", 0, 0, -2, 1), si_unit("1/s", 0, 0, -1, 0),
                  si_unit("s", 0, 0, 1, 0),      si_unit("N.s/m", 1, 0, -1, 0),  si_unit("N.m.s", 1, 2, -1, 0),
                  si_unit("N.s", 1, 1, -1, 0)};
    fmicore::show_rad_in_degrees(info.units);

    fmicore::TableBuilder b(info);
    const auto inputs = [&](unsigned first, const char* prefix, const char* const names[6], const char* lin,
                            const char* ang, const std::string& what) {
        for (int i = 0; i < 6; ++i)
            b.input(first + i, std::string(prefix) + "." + names[i], i < 3 ? lin : ang, what + ", " + names[i]);
    };
    inputs(vr::eta, "eta", kEta6, "m", "rad", "measured pose eta in {n} (the plant's output; continuous psi)");
    inputs(vr::nu, "nu", kNu6, "m/s", "rad/s", "measured body velocity nu (the plant's output)");
    inputs(vr::eta_d, "eta_d", kEta6, "m", "rad", "reference pose eta_d (the mission's output; continuous psi_d)");
    inputs(vr::eta_d_dot, "eta_d_dot", kEta6, "m/s", "rad/s", "reference velocity d(eta_d)/dt (Euler rates)");
    inputs(vr::eta_d_ddot, "eta_d_ddot", kEta6, "m/s2", "rad/s2", "reference acceleration d2(eta_d)/dt2");

    // every output is 0 until the first step: no initial dependency
    const auto output = [&](unsigned ref, const std::string& name, Type type, const char* unit, const std::string& d) {
        b.discrete_output(ref, name, type, unit, d).depends_on_all = false;
    };
    const auto outputs = [&](unsigned first, const char* prefix, const char* const names[6], const char* lin,
                             const char* ang, const std::string& what) {
        for (int i = 0; i < 6; ++i)
            output(first + i, std::string(prefix) + "." + names[i], Type::Float64, i < 3 ? lin : ang,
                   what + ", " + names[i]);
    };
    outputs(vr::tau, "tau", kTau6, "N", "N.m",
            "control force tau = f_hat + tau_pd + alpha in {b} (the plant's input), held over the step");
    outputs(vr::tau_pd, "tau_pd", kTau6, "N", "N.m", "PD part J^T K_d s");
    outputs(vr::f_hat, "f_hat", kTau6, "N", "N.m", "FNN estimate f_hat = W^T Psi(x) (0 for kind = pd)");
    outputs(vr::alpha, "alpha", kTau6, "N", "N.m", "robust term alpha (0 for kind = pd)");
    outputs(vr::s, "s", kEta6, "m/s", "rad/s", "sliding variable s = eta_r_dot - eta_dot");
    output(vr::s_norm, "s_norm", Type::Float64, "", "|s| = sqrt(sum s_i^2) (m/s and rad/s mixed)");
    output(vr::b_norm, "b_norm", Type::Float64, "",
           "||b|| = ||J^-1 s|| (m/s and rad/s mixed; the robust term's boundary layer acts on it)");
    outputs(vr::w_norm, "w_norm", kTau6, "N", "N.m", "||w_k||, the norm of weight column k (<= M[k])");
    output(vr::n_rules, "n_rules", Type::Int32, "", "number of fuzzy rules");
    output(vr::rules_added, "rules_added", Type::Int32, "", "rules added by the last step (0 or 1)");
    output(vr::projection_active, "projection_active", Type::Int32, "",
           "weight columns projected onto ||w_k|| <= M_k by the last step (0..6)");

    // declared bounds (min 0, min 1): what ctrl::validate refuses below them; where it needs
    // more (> 0, K_d positive definite) min/max cannot say it and the description does
    const ctrl::Options d;
    b.string_param(vr::kind, "kind", "controller: adaptive (FNN + PD + robust term) or pd (the baseline)", "adaptive");
    for (int i = 0; i < 6; ++i)
        b.param(vr::lam + i, "lam[" + idx(i) + "]", "1/s",
                "lambda of s = eta_tilde_dot + lambda eta_tilde, DOF " + idx(i) + " (> 0)", d.lam[i])
            .min = 0.0;
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
            const int k = (i >= 3) + (j >= 3);
            b.param(vr::K_d + 6 * i + j, "K_d[" + idx(i) + "," + idx(j) + "]", k == 0 ? "N.s/m" : k == 1 ? "N.s" : "N.m.s",
                    "PD gain K_d (symmetric positive definite: set the mirror entry too), entry (" + idx(i) + "," +
                        idx(j) + ")",
                    d.K_d[6 * i + j]);
        }
    b.param(vr::gamma_w, "gamma_w", "", "weight-law gain (the paper's k, >= 0; 0 = learning off: PD + robust term)",
            d.gamma_w)
        .min = 0.0;
    b.param(vr::sigma, "sigma", "", "width of a new rule in scaled input units (> 0)", d.sigma).min = 0.0;
    b.param(vr::k_e, "k_e", "N", "error threshold of rule growth (>= 0)", d.k_e).min = 0.0;
    b.param(vr::k_md, "k_md", "", "distance threshold of rule growth in scaled units (>= 0)", d.k_md).min = 0.0;
    b.int_param(vr::max_rules, "max_rules", "rule cap (>= 0)", static_cast<long>(d.max_rules)).min = 0.0;
    for (int i = 0; i < 6; ++i)
        b.param(vr::F_max + i, "F_max[" + idx(i) + "]", i < 3 ? "N" : "N.m",
                "bound on network output " + idx(i) + " (> 0); M[" + idx(i) + "] = F_max sqrt(max_rules) by default",
                d.F_max[i])
            .min = 0.0;
    for (int i = 0; i < 6; ++i)
        b.param(vr::M + i, "M[" + idx(i) + "]", i < 3 ? "N" : "N.m",
                "projection radius of weight column " + idx(i) + " (>= 0; 0 = F_max[" + idx(i) + "] sqrt(max_rules))",
                d.M[i])
            .min = 0.0;
    b.param(vr::rho, "rho", "N", "robust gain rho = eps_N + d_B (>= 0)", d.rho).min = 0.0;
    b.param(vr::delta, "delta", "", "boundary-layer width on ||b|| (> 0; m/s and rad/s)", d.delta).min = 0.0;
    b.string_param(vr::robust, "robust", "robust term: boundary (rho b / max(||b||, delta)) or tanh", "boundary");
    b.string_param(vr::inputs, "inputs",
                   "FNN inputs: body (nu_r_dot, nu_r, nu, phi, theta: 20) or eta (+ x, y, z, psi: 24)", "body");
    for (int i = 0; i < ctrl::kMaxInputs; ++i)
        b.param(vr::input_scale + i, "input_scale[" + idx(i) + "]", "",
                "bound x_max of FNN input " + idx(i) + " (>= 0; 0 = the input set's default; inputs 21-24 only for eta)",
                0.0)
            .min = 0.0;
    b.int_param(vr::initial_capacity, "initial_capacity", "preallocated rule slots (>= 1; storage doubles when full)",
                static_cast<long>(d.initial_capacity))
        .min = 1.0;
    b.finish(vr::n_variables);
    return info;
}

}  // namespace

const fmicore::ModelInfo& table() {
    static const fmicore::ModelInfo info = build();
    return info;
}

}  // namespace auvcontroller

// the binding's table, for the core and the build-time tools
const fmicore::ModelInfo& fmicore::model_info() { return auvcontroller::table(); }
