#include "controller_slave.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "../fmicore/format.hpp"
#include "../fmicore/limits.hpp"

namespace auvcontroller {
namespace {

const std::string kInvalid = "invalid parameter: ";

const fmicore::Variable& var(unsigned ref) { return table().variables[ref]; }

bool at_start(const std::vector<double>& values, const std::vector<std::string>& texts, unsigned ref) {
    return fmicore::TableSlave::is_start(table(), values, texts, ref);
}

template <class E>
bool choice(const std::vector<std::string>& texts, unsigned ref, const char* allowed, E& out, std::string& error) {
    if (ctrl::parse(texts[ref], out)) return true;
    error = kInvalid + var(ref).name + " = '" + texts[ref] + "' is not one of " + allowed;
    return false;
}

}  // namespace

bool options_of(const std::vector<double>& values, const std::vector<std::string>& texts, ctrl::Options& o,
                std::string& error) {
    if (!choice(texts, vr::kind, "adaptive, pd", o.kind, error) ||
        !choice(texts, vr::robust, "boundary, tanh", o.robust, error) ||
        !choice(texts, vr::inputs, "body, eta", o.inputs, error))
        return false;
    for (int i = 0; i < 6; ++i) {
        o.lam[i] = values[vr::lam + i];
        o.F_max[i] = values[vr::F_max + i];
        o.M[i] = values[vr::M + i];
    }
    for (int k = 0; k < 36; ++k) o.K_d[k] = values[vr::K_d + k];
    o.gamma_w = values[vr::gamma_w];
    o.sigma = values[vr::sigma];
    o.k_e = values[vr::k_e];
    o.k_md = values[vr::k_md];
    o.max_rules = static_cast<std::int64_t>(values[vr::max_rules]);
    o.rho = values[vr::rho];
    o.delta = values[vr::delta];
    for (int i = 0; i < ctrl::kMaxInputs; ++i) o.input_scale[i] = values[vr::input_scale + i];
    o.initial_capacity = static_cast<std::int64_t>(values[vr::initial_capacity]);
    if (o.kind == ctrl::Kind::pd) {
        // the PD controller has the options lam and K_d only (PDConfig): any other set is a mistake
        for (unsigned k = vr::kind + 1; k < vr::n_variables; ++k) {
            if (k >= vr::lam && k <= vr::K_d_last_) continue;
            if (!at_start(values, texts, k)) {
                error = kInvalid + var(k).name + " is set, but kind = pd has the options lam and K_d only";
                return false;
            }
        }
    }
    if (!ctrl::validate(o, error)) {
        error = kInvalid + error;
        return false;
    }
    return true;
}

ControllerSlave::ControllerSlave() : fmicore::TableSlave(table()) {}

bool ControllerSlave::refresh_initial_outputs(std::string&) {
    return true;  // every output is 0 until the first step
}

bool ControllerSlave::exit_initialization(std::string& error) {
    ctrl::Options o;
    if (!options_of(values_, texts_, o, error)) return false;
    ctrl_ = std::make_unique<ctrl::Controller>(o);
    publish();
    return true;
}

double ControllerSlave::max_substep() const {
    return fmicore::kMaxSubstep;  // no integrator: one controller step per communication step
}

void ControllerSlave::publish() {
    const ctrl::StepOutputs& out = ctrl_->outputs();
    for (int i = 0; i < 6; ++i) {
        values_[vr::tau + i] = out.tau[i];
        values_[vr::tau_pd + i] = out.tau_pd[i];
        values_[vr::f_hat + i] = out.f_hat[i];
        values_[vr::alpha + i] = out.alpha[i];
        values_[vr::s + i] = out.s[i];
        values_[vr::w_norm + i] = out.w_norms[i];
    }
    double ss = 0.0;
    for (int i = 0; i < 6; ++i) ss += out.s[i] * out.s[i];
    values_[vr::s_norm] = std::sqrt(ss);
    values_[vr::b_norm] = out.b_norm;
    values_[vr::n_rules] = static_cast<double>(out.n_rules);
    values_[vr::rules_added] = static_cast<double>(out.rules_added);
    values_[vr::projection_active] = static_cast<double>(out.projection_active);
}

bool ControllerSlave::do_step(double t_c, double /*h*/, long /*n*/, std::string& error) {
    if (!ctrl_) {
        error = "internal: no controller";
        return false;
    }
    const double* v = values_.data();
    const ctrl::StepStatus st =
        ctrl_->step(t_c, v + vr::eta, v + vr::nu, v + vr::eta_d, v + vr::eta_d_dot, v + vr::eta_d_ddot);
    switch (st) {
        case ctrl::StepStatus::ok: publish(); return true;
        case ctrl::StepStatus::time_not_increasing:
            error = "currentCommunicationPoint = " + fmicore::shortest(t_c) +
                    " s does not come after the previous step's " + fmicore::shortest(ctrl_->previous_time()) +
                    " s (the controller's time must increase); step refused";
            return false;
        case ctrl::StepStatus::nonfinite_input:
            for (unsigned k = vr::eta; k <= vr::eta_d_ddot_last_; ++k)
                if (!std::isfinite(values_[k])) {
                    error = var(k).name + " = " + fmicore::shortest(values_[k]) + " is not finite; step refused";
                    return false;
                }
            error = "an input is not finite; step refused";
            return false;
        case ctrl::StepStatus::singular:
            error = "eta.theta = " + fmicore::shortest(values_[vr::eta + 4]) +
                    " rad is at the Euler-angle singularity (|eta.theta| must be < " +
                    fmicore::shortest(std::acos(ctrl::kCosThetaMin)) +
                    " rad: J(eta)^-1 and J_dot are undefined there); step refused";
            return false;
        case ctrl::StepStatus::nonfinite_result:
            error = "the control force or the weights would not be finite at t = " + fmicore::shortest(t_c) +
                    " s (inputs far out of range); step refused";
            return false;
    }
    error = "internal: unknown step status";
    return false;
}

void ControllerSlave::reset() {
    reset_values();
    ctrl_.reset();
}

// extra bytes: a flag and, after initialization, the controller's own state
std::size_t ControllerSlave::extra_size() const { return sizeof(std::uint64_t) + (ctrl_ ? ctrl_->saved_size() : 0); }

void ControllerSlave::save_extra(unsigned char* out) const {
    const std::uint64_t n = ctrl_ ? ctrl_->saved_size() : 0;
    std::memcpy(out, &n, sizeof n);
    if (ctrl_) {
        const std::vector<unsigned char> bytes = ctrl_->save();
        std::memcpy(out + sizeof n, bytes.data(), bytes.size());
    }
}

bool ControllerSlave::load_extra(const std::vector<double>& values, const std::vector<std::string>& texts,
                                 const unsigned char* in, std::size_t size, bool initialized, std::string& error) {
    std::uint64_t n = 0;
    if (size < sizeof n) {
        error = "the controller part of the state is missing";
        return false;
    }
    std::memcpy(&n, in, sizeof n);
    if (n != size - sizeof n) {
        error = "the controller part of the state has " + std::to_string(size - sizeof n) + " bytes, its header says " +
                std::to_string(n);
        return false;
    }
    if (!initialized) {
        if (n != 0) {
            error = "a state before initialization holds no controller";
            return false;
        }
        ctrl_.reset();
        return true;
    }
    ctrl::Options o;
    if (!options_of(values, texts, o, error)) return false;
    auto c = std::make_unique<ctrl::Controller>(o);
    if (!c->load(in + sizeof n, static_cast<std::size_t>(n), error)) return false;
    ctrl_ = std::move(c);
    return true;
}

}  // namespace auvcontroller

namespace fmicore {

std::unique_ptr<Slave> create_slave() { return std::make_unique<auvcontroller::ControllerSlave>(); }

}  // namespace fmicore
