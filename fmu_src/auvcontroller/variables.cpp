#include "variables.hpp"

#include "../fmicore/slave.hpp"

#include <string>

#include "../controller/fnn_controller.hpp"
#include "../fmicore/table_builder.hpp"

#ifndef AUV6DOF_VERSION
#define AUV6DOF_VERSION "0.0.0"
#endif

namespace auvcontroller {
namespace {

using fmicore::Type;
using fmicore::Variability;

const char* const kEta6[6] = {"x", "y", "z", "phi", "theta", "psi"};
const char* const kNu6[6] = {"u", "v", "w", "p", "q", "r"};
const char* const kTau6[6] = {"X", "Y", "Z", "K", "M", "N"};

std::string idx(int i) { return std::to_string(i + 1); }

struct Built {
    fmicore::ModelInfo info;
    Refs refs{};
};

Built build() {
    Built out;
    fmicore::ModelInfo& info = out.info;
    Refs& r = out.refs;
    info = fmicore::project_model("AUVController",
        "The paper's online self-constructing fuzzy-neural-network adaptive controller of a 6-DOF AUV "
        "(tau = f_hat + J^T K_d s + alpha) and its PD baseline (kind = pd); a sampled-data controller: "
        "each step samples the inputs at its start and holds tau over the step", AUV6DOF_VERSION);
    using fmicore::si_unit;
    info.units = {si_unit("N", 1, 1, -2, 0),     si_unit("N.m", 1, 2, -2, 0),  si_unit("m", 0, 1, 0, 0),
                  si_unit("rad", 0, 0, 0, 1),    si_unit("m/s", 0, 1, -1, 0),  si_unit("rad/s", 0, 0, -1, 1),
                  si_unit("m/s2", 0, 1, -2, 0),  si_unit("rad/s2", 0, 0, -2, 1), si_unit("1/s", 0, 0, -1, 0), si_unit("s", 0, 0, 1, 0),
                  si_unit("N.s/m", 1, 0, -1, 0), si_unit("N.m.s", 1, 2, -1, 0), si_unit("N.s", 1, 1, -1, 0)};
    fmicore::show_rad_in_degrees(info.units);

    fmicore::TableBuilder b(info);
    const auto block = [&](const char* prefix, const char* const names[6], const char* lin, const char* ang,
                           const std::string& what) {
        unsigned first = 0;
        for (int i = 0; i < 6; ++i) {
            const unsigned vr = b.input(std::string(prefix) + "." + names[i], i < 3 ? lin : ang, what + ", " + names[i]);
            if (i == 0) first = vr;
        }
        return first;
    };
    r.eta = block("eta", kEta6, "m", "rad", "measured pose eta in {n} (the plant's output; continuous psi)");
    r.nu = block("nu", kNu6, "m/s", "rad/s", "measured body velocity nu (the plant's output)");
    r.eta_d = block("eta_d", kEta6, "m", "rad", "reference pose eta_d (the mission's output; continuous psi_d)");
    r.eta_d_dot = block("eta_d_dot", kEta6, "m/s", "rad/s", "reference velocity d(eta_d)/dt (Euler rates)");
    r.eta_d_ddot = block("eta_d_ddot", kEta6, "m/s2", "rad/s2", "reference acceleration d2(eta_d)/dt2");

    const auto outputs = [&](const char* prefix, const char* const names[6], const char* lin, const char* ang,
                             const std::string& what) {
        unsigned first = 0;
        for (int i = 0; i < 6; ++i) {
            const unsigned vr = b.output(std::string(prefix) + "." + names[i], Type::Float64, Variability::discrete,
                                         i < 3 ? lin : ang, what + ", " + names[i]);
            b.last().depends_on_all = false;  // 0 until the first step
            if (i == 0) first = vr;
        }
        return first;
    };
    r.tau = outputs("tau", kTau6, "N", "N.m", "control force tau = f_hat + tau_pd + alpha in {b} (the plant's input), "
                                             "held over the step");
    r.tau_pd = outputs("tau_pd", kTau6, "N", "N.m", "PD part J^T K_d s");
    r.f_hat = outputs("f_hat", kTau6, "N", "N.m", "FNN estimate f_hat = W^T Psi(x) (0 for kind = pd)");
    r.alpha = outputs("alpha", kTau6, "N", "N.m", "robust term alpha (0 for kind = pd)");
    r.s = outputs("s", kEta6, "m/s", "rad/s", "sliding variable s = eta_r_dot - eta_dot");
    r.s_norm = b.output("s_norm", Type::Float64, Variability::discrete, "",
                        "|s| = sqrt(sum s_i^2) (m/s and rad/s mixed)");
    b.last().depends_on_all = false;
    r.b_norm = b.output("b_norm", Type::Float64, Variability::discrete, "",
                        "||b|| = ||J^-1 s|| (m/s and rad/s mixed; the robust term's boundary layer acts on it)");
    b.last().depends_on_all = false;
    r.w_norm = outputs("w_norm", kTau6, "N", "N.m", "||w_k||, the norm of weight column k (<= M[k])");
    r.n_rules = b.output("n_rules", Type::Int32, Variability::discrete, "", "number of fuzzy rules");
    b.last().depends_on_all = false;
    r.rules_added = b.output("rules_added", Type::Int32, Variability::discrete, "", "rules added by the last step (0 or 1)");
    b.last().depends_on_all = false;
    r.projection_active = b.output("projection_active", Type::Int32, Variability::discrete, "",
                                   "weight columns projected onto ||w_k|| <= M_k by the last step (0..6)");
    b.last().depends_on_all = false;

    const ctrl::Options d;
    r.kind = b.string_param("kind", "controller: adaptive (FNN + PD + robust term) or pd (the baseline)", "adaptive");
    for (int i = 0; i < 6; ++i) {
        const unsigned vr = b.param("lam[" + idx(i) + "]", "1/s",
                                    "lambda of s = eta_tilde_dot + lambda eta_tilde, DOF " + idx(i) + " (> 0)", d.lam[i]);
        if (i == 0) r.lam = vr;
    }
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
            const int k = (i >= 3) + (j >= 3);
            const unsigned vr = b.param("K_d[" + idx(i) + "," + idx(j) + "]", k == 0 ? "N.s/m" : k == 1 ? "N.s" : "N.m.s",
                                        "PD gain K_d (symmetric positive definite: set the mirror entry too), entry (" +
                                            idx(i) + "," + idx(j) + ")",
                                        d.K_d[6 * i + j]);
            if (i == 0 && j == 0) r.K_d = vr;
        }
    r.gamma_w = b.param("gamma_w", "", "weight-law gain (the paper's k; 0 = learning off: PD + robust term)", d.gamma_w);
    r.sigma = b.param("sigma", "", "width of a new rule in scaled input units (> 0)", d.sigma);
    r.k_e = b.param("k_e", "N", "error threshold of rule growth (>= 0)", d.k_e);
    r.k_md = b.param("k_md", "", "distance threshold of rule growth in scaled units (>= 0)", d.k_md);
    r.max_rules = b.int_param("max_rules", "rule cap (>= 0)", static_cast<long>(d.max_rules));
    for (int i = 0; i < 6; ++i) {
        const unsigned vr = b.param("F_max[" + idx(i) + "]", i < 3 ? "N" : "N.m",
                                    "bound on network output " + idx(i) + " (> 0); M[" + idx(i) +
                                        "] = F_max sqrt(max_rules) by default",
                                    d.F_max[i]);
        if (i == 0) r.F_max = vr;
    }
    for (int i = 0; i < 6; ++i) {
        const unsigned vr = b.param("M[" + idx(i) + "]", i < 3 ? "N" : "N.m",
                                    "projection radius of weight column " + idx(i) + " (0 = F_max[" + idx(i) +
                                        "] sqrt(max_rules))",
                                    d.M[i]);
        if (i == 0) r.M = vr;
    }
    r.rho = b.param("rho", "N", "robust gain rho = eps_N + d_B (>= 0)", d.rho);
    r.delta = b.param("delta", "", "boundary-layer width on ||b|| (> 0; m/s and rad/s)", d.delta);
    r.robust = b.string_param("robust", "robust term: boundary (rho b / max(||b||, delta)) or tanh", "boundary");
    r.inputs = b.string_param("inputs", "FNN inputs: body (nu_r_dot, nu_r, nu, phi, theta: 20) or eta (+ x, y, z, psi: 24)",
                              "body");
    for (int i = 0; i < ctrl::kMaxInputs; ++i) {
        const unsigned vr =
            b.param("input_scale[" + idx(i) + "]", "",
                    "bound x_max of FNN input " + idx(i) + " (0 = the input set's default; inputs 21-24 only for eta)",
                    0.0);
        if (i == 0) r.input_scale = vr;
    }
    r.initial_capacity = b.int_param("initial_capacity", "preallocated rule slots (>= 1; storage doubles when full)",
                                     static_cast<long>(d.initial_capacity));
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

}  // namespace auvcontroller

// the table is what the FMU binary and the build-time tools know of the model
namespace fmicore {

const ModelInfo& model_info() { return auvcontroller::table(); }

}  // namespace fmicore
