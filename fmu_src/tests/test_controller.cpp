// Native tests of the controller core (no FMI): option checks naming the option, the PD and the
// adaptive step's structure, refusals that change nothing, the projection bound, and a saved state
// that continues bit for bit. The agreement with the Python controllers is tests/fmu/.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>

#include "../controller/fnn_controller.hpp"

namespace {

int failures = 0;

void check(bool ok, const std::string& what) {
    if (!ok) {
        std::printf("FAIL: %s\n", what.c_str());
        ++failures;
    }
}

bool refused(const ctrl::Options& o, const std::string& names) {
    std::string e;
    const bool ok = ctrl::validate(o, e);
    if (ok || e.find(names) == std::string::npos) {
        std::printf("  validate: expected a refusal naming '%s', got '%s'\n", names.c_str(), e.c_str());
        return false;
    }
    return true;
}

struct Inputs {
    double eta[6], nu[6], eta_d[6], eta_d_dot[6], eta_d_ddot[6];
};

Inputs random_inputs(std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Inputs in{};
    for (int i = 0; i < 6; ++i) {
        const double scale = i < 3 ? 2.0 : 0.3;
        in.eta[i] = scale * u(rng);
        in.nu[i] = scale * u(rng);
        in.eta_d[i] = in.eta[i] + 0.5 * scale * u(rng);
        in.eta_d_dot[i] = scale * u(rng);
        in.eta_d_ddot[i] = 0.1 * scale * u(rng);
    }
    return in;
}

ctrl::StepStatus step(ctrl::Controller& c, double t, const Inputs& in) {
    return c.step(t, in.eta, in.nu, in.eta_d, in.eta_d_dot, in.eta_d_ddot);
}

bool same(const ctrl::StepOutputs& a, const ctrl::StepOutputs& b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void test_options() {
    ctrl::Options o;
    std::string e;
    check(ctrl::validate(o, e), "defaults are valid: " + e);
    ctrl::Options bad = o;
    bad.sigma = -1.0;
    check(refused(bad, "sigma"), "sigma < 0 refused");
    bad = o;
    bad.lam[3] = 0.0;
    check(refused(bad, "lam[4]"), "lam[4] = 0 refused (1-based name)");
    bad = o;
    bad.K_d[1] = 5.0;
    check(refused(bad, "K_d[1,2]"), "an asymmetric K_d names the pair");
    bad = o;
    bad.K_d[0] = -1.0;
    check(refused(bad, "positive definite"), "an indefinite K_d refused");
    bad = o;
    bad.input_scale[21] = 1.0;
    check(refused(bad, "input_scale[22]"), "input_scale[22] with 20 inputs refused");
    bad.inputs = ctrl::InputSet::eta;
    check(ctrl::validate(bad, e), "input_scale[22] with the eta inputs accepted: " + e);
    bad = o;
    bad.max_rules = 2000000000;
    check(refused(bad, "max_rules"), "max_rules beyond the 1 GiB storage limit refused");
    bad = o;
    bad.gamma_w = std::nan("");
    check(refused(bad, "gamma_w"), "a NaN gain refused");
}

void test_pd() {
    ctrl::Options o;
    o.kind = ctrl::Kind::pd;
    ctrl::Controller c(o);
    const double z[6] = {0, 0, 0, 0, 0, 0};
    const double eta_d[6] = {1.0, 0, 0, 0, 0, 0};
    check(c.step(0.0, z, z, eta_d, z, z) == ctrl::StepStatus::ok, "PD step");
    // J^T K_d lambda eta_tilde = 2e4 * 0.1 * 1 m (the Python docstring's example)
    check(c.outputs().tau[0] == 2000.0, "PD tau_X = 2000 N");
    check(c.outputs().n_rules == 0 && c.outputs().alpha[0] == 0.0, "PD has no rules and no robust term");
}

void test_adaptive_structure() {
    ctrl::Controller c{ctrl::Options()};
    std::mt19937_64 rng(1);
    double t = 0.0;
    for (int k = 0; k < 400; ++k, t += 0.01) {
        const Inputs in = random_inputs(rng);
        check(step(c, t, in) == ctrl::StepStatus::ok, "adaptive step");
        const ctrl::StepOutputs& out = c.outputs();
        for (int i = 0; i < 6; ++i)
            check(out.tau[i] == out.f_hat[i] + out.tau_pd[i] + out.alpha[i], "tau = f_hat + tau_pd + alpha");
    }
    check(c.n_rules() > 10, "random inputs grow rules (" + std::to_string(c.n_rules()) + ")");
    // learning off: no rules, tau = tau_pd + alpha
    ctrl::Options off;
    off.gamma_w = 0.0;
    ctrl::Controller c0(off);
    const Inputs in = random_inputs(rng);
    check(step(c0, 0.0, in) == ctrl::StepStatus::ok && c0.n_rules() == 0 && c0.outputs().f_hat[0] == 0.0,
          "gamma_w = 0: no rule, f_hat = 0");
}

void test_refusals_change_nothing() {
    ctrl::Controller c{ctrl::Options()};
    std::mt19937_64 rng(2);
    for (int k = 0; k < 50; ++k) step(c, 0.01 * k, random_inputs(rng));
    const std::vector<unsigned char> before = c.save();
    Inputs in = random_inputs(rng);
    check(step(c, 0.49, in) == ctrl::StepStatus::time_not_increasing, "a repeated time refused");
    check(step(c, 0.2, in) == ctrl::StepStatus::time_not_increasing, "a decreasing time refused");
    in.eta[4] = 0.5 * 3.141592653589793;
    check(step(c, 0.5, in) == ctrl::StepStatus::singular, "theta at 90 deg refused");
    in = random_inputs(rng);
    in.nu[2] = std::nan("");
    check(step(c, 0.5, in) == ctrl::StepStatus::nonfinite_input, "a NaN input refused");
    in = random_inputs(rng);
    in.eta_d[0] = 1e300;
    check(step(c, 0.5, in) == ctrl::StepStatus::nonfinite_result, "an overflowing step refused");
    check(c.save() == before, "the refused steps changed nothing");
}

void test_projection_bound() {
    ctrl::Options o;
    o.gamma_w = 1e9;
    ctrl::Controller c(o);
    std::mt19937_64 rng(3);
    long projected = 0;
    for (int k = 0; k < 2000; ++k) {
        step(c, 0.01 * k, random_inputs(rng));
        projected += c.outputs().projection_active > 0;
        for (int col = 0; col < 6; ++col) {
            double ss = 0.0;
            for (long j = 0; j < c.n_rules(); ++j) ss += c.weights(j)[col] * c.weights(j)[col];
            const double bound = o.F_max[col] * std::sqrt(500.0);
            check(std::sqrt(ss) <= bound * (1.0 + 1e-12), "||w_k|| <= M_k");
        }
    }
    check(projected > 1000, "the projection was active in most steps (" + std::to_string(projected) + ")");
}

void test_state_round_trip() {
    for (ctrl::InputSet set : {ctrl::InputSet::body, ctrl::InputSet::eta}) {
        ctrl::Options o;
        o.inputs = set;
        o.robust = set == ctrl::InputSet::eta ? ctrl::Robust::tanh : ctrl::Robust::boundary;
        o.initial_capacity = 2;  // the storage doubles many times
        ctrl::Controller a(o);
        std::mt19937_64 rng(4);
        for (int k = 0; k < 300; ++k) step(a, 0.01 * k, random_inputs(rng));
        const std::vector<unsigned char> bytes = a.save();
        check(bytes.size() == a.saved_size(), "saved_size");
        ctrl::Controller b(o);
        std::string e;
        check(b.load(bytes.data(), bytes.size(), e), "load: " + e);
        check(b.n_rules() == a.n_rules() && same(a.outputs(), b.outputs()), "loaded rules and outputs");
        std::mt19937_64 rng_b = rng;
        for (int k = 300; k < 600; ++k) {
            step(a, 0.01 * k, random_inputs(rng));
            step(b, 0.01 * k, random_inputs(rng_b));
            if (!same(a.outputs(), b.outputs())) {
                check(false, "a restored controller continues bit for bit (step " + std::to_string(k) + ")");
                break;
            }
        }
        check(!b.load(bytes.data(), bytes.size() - 1, e), "a cut state refused");
        ctrl::Options other = o;
        other.inputs = set == ctrl::InputSet::body ? ctrl::InputSet::eta : ctrl::InputSet::body;
        ctrl::Controller d(other);
        check(!d.load(bytes.data(), bytes.size(), e), "a state of the other input set refused");
    }
}

}  // namespace

int main() {
    test_options();
    test_pd();
    test_adaptive_structure();
    test_refusals_change_nothing();
    test_projection_bound();
    test_state_round_trip();
    if (failures) {
        std::printf("%d check(s) failed\n", failures);
        return 1;
    }
    std::printf("controller core: all checks passed\n");
    return 0;
}
