#include "fnn_controller.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>
#include <utility>

#include "../fmicore/format.hpp"

namespace ctrl {
namespace {

// Offsets of the step's scratch buffer, the layout of controllers._kernels' ``out``.
constexpr int S = 0, B = 6, TAU_PD = 12, ALPHA = 18, F_HAT = 24, TAU = 30, W_NORMS = 36, NU_R = 42, NU_R_DOT = 48;
constexpr int X_BAR = 54;
constexpr int kScratch = X_BAR + kMaxInputs;

const double kPaperKd[6] = {2e4, 2e4, 2e4, 3e5, 3e5, 3e5};
const double kScaleBody[kInputsBody] = {0.5, 0.5, 0.5, 0.2, 0.2, 0.2, 3.0, 1.0, 1.0, 0.5,
                                        0.5, 0.5, 3.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.5, 0.5};
const double kPi = 3.141592653589793;
const double kScaleEta[kInputsEta] = {0.5, 0.5, 0.5, 0.2, 0.2,    0.2,    3.0, 1.0, 1.0, 0.5, 0.5, 0.5,
                                      3.0, 1.0, 1.0, 0.5, 0.5,    0.5,    1000.0, 1000.0, 100.0, 0.5, 0.5, kPi};

// every number of a message in the shortest form that reads back as the same double
std::string g(double x) { return fmicore::shortest(x); }

std::string idx(int i) { return std::to_string(i + 1); }

bool all_finite(const double* a, int n) {
    for (int i = 0; i < n; ++i)
        if (!std::isfinite(a[i])) return false;
    return true;
}

// option 'name' must be finite and >= low (> low if strict)
bool check_real(const std::string& name, double v, double low, bool strict, std::string& error) {
    if (!std::isfinite(v)) {
        error = name + " = " + g(v) + " must be finite";
        return false;
    }
    if (v < low || (strict && v == low)) {
        error = name + " = " + g(v) + " must be " + (strict ? "> " : ">= ") + g(low);
        return false;
    }
    return true;
}

// Cholesky of a symmetric 6x6 matrix: true if positive definite.
bool positive_definite(const double* A) {
    double L[36] = {};
    for (int j = 0; j < 6; ++j) {
        double d = A[6 * j + j];
        for (int k = 0; k < j; ++k) d -= L[6 * j + k] * L[6 * j + k];
        if (!(d > 0.0)) return false;
        L[6 * j + j] = std::sqrt(d);
        for (int i = j + 1; i < 6; ++i) {
            double v = A[6 * i + j];
            for (int k = 0; k < j; ++k) v -= L[6 * i + k] * L[6 * j + k];
            L[6 * i + j] = v / L[6 * j + j];
        }
    }
    return true;
}

// The largest rule storage of the Python FNN for these options (controllers._validate.rule_storage):
// the same limit refuses the same configurations.
bool check_storage(const Options& o, std::string& error) {
    const double row = 8.0 * (2.0 * n_inputs(o.inputs) + 6.0 + 1.0);
    const double initial = static_cast<double>(o.initial_capacity) * row;
    if (initial > kMaxRuleStorageBytes) {
        error = "initial_capacity = " + std::to_string(o.initial_capacity) + " preallocated rule slots need " +
                g(initial / kMaxRuleStorageBytes) + " GiB; the limit is 1 GiB";
        return false;
    }
    double slots = static_cast<double>(o.initial_capacity);
    while (slots < static_cast<double>(o.max_rules)) slots *= 2.0;
    if (slots * row > kMaxRuleStorageBytes) {
        error = "max_rules = " + std::to_string(o.max_rules) + " rules need " + g(slots * row / kMaxRuleStorageBytes) +
                " GiB of rule storage; the limit is 1 GiB";
        return false;
    }
    return true;
}

}  // namespace

int n_inputs(InputSet s) { return s == InputSet::eta ? kInputsEta : kInputsBody; }

double default_input_scale(InputSet s, int i) { return s == InputSet::eta ? kScaleEta[i] : kScaleBody[i]; }

Options::Options() {
    for (int i = 0; i < 6; ++i) K_d[6 * i + i] = kPaperKd[i];
}

const char* to_string(Kind k) { return k == Kind::pd ? "pd" : "adaptive"; }
const char* to_string(Robust r) { return r == Robust::tanh ? "tanh" : "boundary"; }
const char* to_string(InputSet s) { return s == InputSet::eta ? "eta" : "body"; }

bool parse(const std::string& text, Kind& out) {
    if (text == "adaptive") out = Kind::adaptive;
    else if (text == "pd") out = Kind::pd;
    else return false;
    return true;
}

bool parse(const std::string& text, Robust& out) {
    if (text == "boundary") out = Robust::boundary;
    else if (text == "tanh") out = Robust::tanh;
    else return false;
    return true;
}

bool parse(const std::string& text, InputSet& out) {
    if (text == "body") out = InputSet::body;
    else if (text == "eta") out = InputSet::eta;
    else return false;
    return true;
}

bool validate(const Options& o, std::string& error) {
    for (int i = 0; i < 6; ++i)
        if (!check_real("lam[" + idx(i) + "]", o.lam[i], 0.0, true, error)) return false;
    double kmax = 0.0;
    for (int k = 0; k < 36; ++k) {
        if (!std::isfinite(o.K_d[k])) {
            error = "K_d[" + idx(k / 6) + "," + idx(k % 6) + "] = " + g(o.K_d[k]) + " must be finite";
            return false;
        }
        kmax = std::fmax(kmax, std::fabs(o.K_d[k]));
    }
    for (int i = 0; i < 6; ++i)
        for (int j = i + 1; j < 6; ++j)
            if (std::fabs(o.K_d[6 * i + j] - o.K_d[6 * j + i]) > 1e-9 * kmax) {
                error = "K_d[" + idx(i) + "," + idx(j) + "] = " + g(o.K_d[6 * i + j]) + " and K_d[" + idx(j) + "," +
                        idx(i) + "] = " + g(o.K_d[6 * j + i]) + " differ: K_d must be symmetric (K_d = K_d^T > 0)";
                return false;
            }
    if (!positive_definite(o.K_d)) {
        error = "K_d is not positive definite (K_d = K_d^T > 0; the default is diag(2e4, 2e4, 2e4, 3e5, 3e5, 3e5))";
        return false;
    }
    if (!check_real("gamma_w", o.gamma_w, 0.0, false, error) || !check_real("sigma", o.sigma, 0.0, true, error) ||
        !check_real("k_e", o.k_e, 0.0, false, error) || !check_real("k_md", o.k_md, 0.0, false, error))
        return false;
    if (o.max_rules < 0) {
        error = "max_rules = " + std::to_string(o.max_rules) + " must be >= 0";
        return false;
    }
    for (int i = 0; i < 6; ++i)
        if (!check_real("F_max[" + idx(i) + "]", o.F_max[i], 0.0, true, error)) return false;
    for (int i = 0; i < 6; ++i)
        if (!check_real("M[" + idx(i) + "]", o.M[i], 0.0, false, error)) return false;
    if (!check_real("rho", o.rho, 0.0, false, error) || !check_real("delta", o.delta, 0.0, true, error)) return false;
    const int n_in = n_inputs(o.inputs);
    for (int i = 0; i < kMaxInputs; ++i) {
        const std::string name = "input_scale[" + idx(i) + "]";
        if (i >= n_in) {
            if (o.input_scale[i] != 0.0) {
                error = name + " = " + g(o.input_scale[i]) + " is set, but inputs = \"" + to_string(o.inputs) +
                        "\" has " + std::to_string(n_in) + " inputs (leave it 0)";
                return false;
            }
        } else if (!check_real(name, o.input_scale[i], 0.0, false, error)) {
            return false;
        }
    }
    if (o.initial_capacity < 1) {
        error = "initial_capacity = " + std::to_string(o.initial_capacity) + " must be >= 1";
        return false;
    }
    return check_storage(o, error);
}

Controller::Controller(const Options& o) : opt_(o), n_in_(n_inputs(o.inputs)) {
    // projection radii M_k = F_max,k sqrt(max_rules) unless given (AdaptiveConfig.projection_radius)
    const double root = std::sqrt(static_cast<double>(o.max_rules > 1 ? o.max_rules : 1));
    for (int k = 0; k < 6; ++k) Mk_[k] = o.M[k] > 0.0 ? o.M[k] : o.F_max[k] * root;
    for (int i = 0; i < kMaxInputs; ++i)
        scale_[i] = i < n_in_ ? (o.input_scale[i] > 0.0 ? o.input_scale[i] : default_input_scale(o.inputs, i)) : 1.0;
    kmd2_ = o.k_md * o.k_md;
    grow_storage(static_cast<std::size_t>(o.initial_capacity));
}

void Controller::grow_storage(std::size_t rules) {
    if (rules <= capacity_) return;
    std::size_t cap = capacity_ ? capacity_ : 1;
    while (cap < rules) cap *= 2;
    C_.resize(cap * kMaxInputs, 0.0);
    inv_sig2_.resize(cap, 0.0);
    W_.resize(cap * 6, 0.0);
    W_next_.resize(cap * 6, 0.0);
    psi_.resize(cap + 1, 0.0);
    capacity_ = cap;
}

// controllers._kernels.tracking_front: kinematics, s, b, tau_PD, nu_r, nu_r_dot (inputs checked).
void Controller::tracking_front(const double* eta, const double* nu, const double* eta_d, const double* eta_d_dot,
                                const double* eta_d_ddot, double* out) const {
    const double* lam = opt_.lam;
    const double* Kd = opt_.K_d;
    const double phi = eta[3], theta = eta[4], psi = eta[5];
    const double cphi = std::cos(phi), sphi = std::sin(phi);
    const double cth = std::cos(theta), sth = std::sin(theta);
    const double cpsi = std::cos(psi), spsi = std::sin(psi);
    const double tth = sth / cth;
    double R[3][3], T[3][3], Ti[3][3];
    R[0][0] = cpsi * cth;
    R[0][1] = -spsi * cphi + cpsi * sth * sphi;
    R[0][2] = spsi * sphi + cpsi * cphi * sth;
    R[1][0] = spsi * cth;
    R[1][1] = cpsi * cphi + sphi * sth * spsi;
    R[1][2] = -cpsi * sphi + sth * spsi * cphi;
    R[2][0] = -sth;
    R[2][1] = cth * sphi;
    R[2][2] = cth * cphi;
    T[0][0] = 1.0;
    T[0][1] = sphi * tth;
    T[0][2] = cphi * tth;
    T[1][0] = 0.0;
    T[1][1] = cphi;
    T[1][2] = -sphi;
    T[2][0] = 0.0;
    T[2][1] = sphi / cth;
    T[2][2] = cphi / cth;
    Ti[0][0] = 1.0;
    Ti[0][1] = 0.0;
    Ti[0][2] = -sth;
    Ti[1][0] = 0.0;
    Ti[1][1] = cphi;
    Ti[1][2] = cth * sphi;
    Ti[2][0] = 0.0;
    Ti[2][1] = -sphi;
    Ti[2][2] = cth * cphi;
    double eta_dot[6];
    for (int i = 0; i < 3; ++i) {
        double a = 0.0, c = 0.0;
        for (int j = 0; j < 3; ++j) {
            a += R[i][j] * nu[j];
            c += T[i][j] * nu[3 + j];
        }
        eta_dot[i] = a;
        eta_dot[3 + i] = c;
    }
    double eta_r_dot[6], eta_r_ddot[6];
    for (int i = 0; i < 6; ++i) {
        eta_r_dot[i] = eta_d_dot[i] + lam[i] * (eta_d[i] - eta[i]);
        eta_r_ddot[i] = eta_d_ddot[i] + lam[i] * (eta_d_dot[i] - eta_dot[i]);
        out[S + i] = eta_r_dot[i] - eta_dot[i];
    }
    for (int i = 0; i < 3; ++i) {
        double a = 0.0, c = 0.0, d = 0.0, e = 0.0;
        for (int j = 0; j < 3; ++j) {
            a += R[j][i] * eta_r_dot[j];
            c += Ti[i][j] * eta_r_dot[3 + j];
            d += R[j][i] * out[S + j];
            e += Ti[i][j] * out[S + 3 + j];
        }
        out[NU_R + i] = a;
        out[NU_R + 3 + i] = c;
        out[B + i] = d;
        out[B + 3 + i] = e;
    }
    // J_dot nu_r: the upper block R S(omega) nu_r1 with omega = nu_2
    const double p = nu[3], q = nu[4], r = nu[5];
    const double v0 = out[NU_R], v1 = out[NU_R + 1], v2 = out[NU_R + 2];
    const double sw0 = q * v2 - r * v1;
    const double sw1 = r * v0 - p * v2;
    const double sw2 = p * v1 - q * v0;
    const double dphi = eta_dot[3], dth = eta_dot[4];
    const double sec2 = 1.0 / (cth * cth);
    const double Td01 = cphi * tth * dphi + sphi * sec2 * dth;
    const double Td02 = -sphi * tth * dphi + cphi * sec2 * dth;
    const double Td11 = -sphi * dphi;
    const double Td12 = -cphi * dphi;
    const double Td21 = cphi / cth * dphi + sphi * sth * sec2 * dth;
    const double Td22 = -sphi / cth * dphi + cphi * sth * sec2 * dth;
    const double w1 = out[NU_R + 4], w2 = out[NU_R + 5];
    double a_upper[3], a_lower[3];
    a_upper[0] = eta_r_ddot[0] - (R[0][0] * sw0 + R[0][1] * sw1 + R[0][2] * sw2);
    a_upper[1] = eta_r_ddot[1] - (R[1][0] * sw0 + R[1][1] * sw1 + R[1][2] * sw2);
    a_upper[2] = eta_r_ddot[2] - (R[2][0] * sw0 + R[2][1] * sw1 + R[2][2] * sw2);
    a_lower[0] = eta_r_ddot[3] - (Td01 * w1 + Td02 * w2);
    a_lower[1] = eta_r_ddot[4] - (Td11 * w1 + Td12 * w2);
    a_lower[2] = eta_r_ddot[5] - (Td21 * w1 + Td22 * w2);
    for (int i = 0; i < 3; ++i) {
        double a = 0.0, c = 0.0;
        for (int j = 0; j < 3; ++j) {
            a += R[j][i] * a_upper[j];
            c += Ti[i][j] * a_lower[j];
        }
        out[NU_R_DOT + i] = a;
        out[NU_R_DOT + 3 + i] = c;
    }
    double ks[6];
    for (int i = 0; i < 6; ++i) {
        double a = 0.0;
        for (int j = 0; j < 6; ++j) a += Kd[6 * i + j] * out[S + j];
        ks[i] = a;
    }
    for (int i = 0; i < 3; ++i) {
        double a = 0.0, c = 0.0;
        for (int j = 0; j < 3; ++j) {
            a += R[j][i] * ks[j];
            c += T[j][i] * ks[3 + j];
        }
        out[TAU_PD + i] = a;
        out[TAU_PD + 3 + i] = c;
    }
}

// controllers._kernels.fnn_forward (isotropic): softmax firing psi_ and f = W^T psi over the first
// n rules; returns min ||x_bar - c_j||^2 (+inf without rules).
double Controller::forward(const double* xbar, std::int64_t n, double* f) {
    double dmin2 = std::numeric_limits<double>::infinity();
    double lmax = -std::numeric_limits<double>::infinity();
    const std::size_t nn = static_cast<std::size_t>(n);
    for (std::size_t j = 0; j < nn; ++j) {
        const double* c = &C_[j * kMaxInputs];
        // four partial sums, combined as (a0 + a1) + (a2 + a3): the kernel's order
        double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
        int i = 0;
        while (i + 4 <= n_in_) {
            const double d0 = xbar[i] - c[i];
            const double d1 = xbar[i + 1] - c[i + 1];
            const double d2 = xbar[i + 2] - c[i + 2];
            const double d3 = xbar[i + 3] - c[i + 3];
            a0 += d0 * d0;
            a1 += d1 * d1;
            a2 += d2 * d2;
            a3 += d3 * d3;
            i += 4;
        }
        while (i < n_in_) {
            const double d0 = xbar[i] - c[i];
            a0 += d0 * d0;
            ++i;
        }
        const double d2 = (a0 + a1) + (a2 + a3);
        const double z = d2 * inv_sig2_[j];
        if (d2 < dmin2) dmin2 = d2;
        psi_[j] = -z;
        if (-z > lmax) lmax = -z;
    }
    for (int k = 0; k < 6; ++k) f[k] = 0.0;
    if (n == 0) return dmin2;
    double tot = 0.0;
    double acc[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};  // f in registers (f may alias the storage)
    for (std::size_t j = 0; j < nn; ++j) {
        // a firing below exp(-200) of the largest is 0 (no subnormals in the forward pass)
        const double dz = psi_[j] - lmax;
        const double e = dz > -200.0 ? std::exp(dz) : 0.0;
        psi_[j] = e;
        tot += e;
        const double* w = &W_[j * 6];
        for (int k = 0; k < 6; ++k) acc[k] += w[k] * e;
    }
    const double inv = 1.0 / tot;
    for (std::size_t j = 0; j < nn; ++j) psi_[j] *= inv;
    for (int k = 0; k < 6; ++k) f[k] = acc[k] * inv;
    return dmin2;
}

StepStatus Controller::step(double t, const double eta[6], const double nu[6], const double eta_d[6],
                            const double eta_d_dot[6], const double eta_d_ddot[6]) {
    if (!std::isfinite(t) || (has_prev_ && !(t > t_prev_))) return StepStatus::time_not_increasing;
    if (!all_finite(eta, 6) || !all_finite(nu, 6) || !all_finite(eta_d, 6) || !all_finite(eta_d_dot, 6) ||
        !all_finite(eta_d_ddot, 6))
        return StepStatus::nonfinite_input;
    if (std::cos(eta[4]) < kCosThetaMin) return StepStatus::singular;
    const double dt = has_prev_ ? t - t_prev_ : 0.0;
    double o[kScratch] = {};
    tracking_front(eta, nu, eta_d, eta_d_dot, eta_d_ddot, o);
    double nb = 0.0;
    for (int i = 0; i < 6; ++i) nb += o[B + i] * o[B + i];
    nb = std::sqrt(nb);
    StepOutputs next;
    std::int64_t n = n_;
    if (opt_.kind == Kind::pd) {
        for (int i = 0; i < 6; ++i) o[TAU + i] = o[TAU_PD + i];
    } else {
        // robust term (boundary layer or tanh form)
        double gr;
        if (opt_.robust == Robust::boundary)
            gr = opt_.rho / (nb > opt_.delta ? nb : opt_.delta);
        else
            gr = nb > 0.0 ? opt_.rho * std::tanh(nb / opt_.delta) / nb : opt_.rho / opt_.delta;
        for (int i = 0; i < 6; ++i) o[ALPHA + i] = gr * o[B + i];
        // FNN input x_bar = clip(x / x_max, -1, 1)
        double* xbar = o + X_BAR;
        for (int i = 0; i < 6; ++i) {
            xbar[i] = o[NU_R_DOT + i];
            xbar[6 + i] = o[NU_R + i];
            xbar[12 + i] = nu[i];
        }
        if (opt_.inputs == InputSet::eta) {
            for (int i = 0; i < 5; ++i) xbar[18 + i] = eta[i];
            xbar[23] = std::atan2(std::sin(eta[5]), std::cos(eta[5]));
        } else {
            xbar[18] = eta[3];
            xbar[19] = eta[4];
        }
        for (int i = 0; i < n_in_; ++i) {
            double v = xbar[i] / scale_[i];
            if (v > 1.0) v = 1.0;
            else if (v < -1.0) v = -1.0;
            xbar[i] = v;
        }
        const double dmin2 = forward(xbar, n, o + F_HAT);
        const bool can_grow = opt_.gamma_w > 0.0 && n < opt_.max_rules;
        if (can_grow) {
            double ee = 0.0;
            for (int i = 0; i < 6; ++i) {
                const double e = o[TAU_PD + i] + o[ALPHA + i];
                ee += e * e;
            }
            if (ee > opt_.k_e * opt_.k_e && dmin2 > kmd2_) {
                // a rule at x_bar with the weights f_hat(x_bar) of the network before it, clipped
                // into the projection ball (FNN.add_rule); it is part of the state only on success
                grow_storage(static_cast<std::size_t>(n) + 1);
                const std::size_t j = static_cast<std::size_t>(n);
                double ss[6] = {0, 0, 0, 0, 0, 0};
                for (std::size_t r = 0; r < j; ++r)
                    for (int k = 0; k < 6; ++k) ss[k] += W_[r * 6 + k] * W_[r * 6 + k];
                for (int k = 0; k < 6; ++k) {
                    // numpy's maximum, sqrt and clip, comparison for comparison (signed zeros too)
                    const double left = Mk_[k] * Mk_[k] - ss[k];
                    const double room = std::sqrt(left >= 0.0 ? left : 0.0);
                    double w = o[F_HAT + k];
                    w = w > -room ? w : -room;
                    w = w < room ? w : room;
                    W_[j * 6 + k] = w;
                }
                std::memcpy(&C_[j * kMaxInputs], xbar, sizeof(double) * static_cast<std::size_t>(n_in_));
                inv_sig2_[j] = 1.0 / (opt_.sigma * opt_.sigma);
                n = n_ + 1;
                next.rules_added = 1;
                forward(xbar, n, o + F_HAT);
            }
        }
        for (int i = 0; i < 6; ++i) o[TAU + i] = o[F_HAT + i] + o[TAU_PD + i] + o[ALPHA + i];
        // weight law (eq 30): an Euler step into W_next_, then radial projection onto ||w_k|| <= M_k
        const double gain = opt_.gamma_w * dt;
        double ss[6] = {0, 0, 0, 0, 0, 0};
        double gb[6];
        for (int k = 0; k < 6; ++k) gb[k] = gain * o[B + k];
        const std::size_t nn = static_cast<std::size_t>(n);
        for (std::size_t j = 0; j < nn; ++j) {
            const double pj = psi_[j];
            for (int k = 0; k < 6; ++k) {
                const double w = W_[j * 6 + k] + gb[k] * pj;
                W_next_[j * 6 + k] = w;
                ss[k] += w * w;
            }
        }
        if (!all_finite(ss, 6)) return StepStatus::nonfinite_result;
        for (int k = 0; k < 6; ++k) {
            double nrm = std::sqrt(ss[k]);
            if (nrm > Mk_[k]) {
                const double c = Mk_[k] / nrm;
                for (std::size_t j = 0; j < nn; ++j) W_next_[j * 6 + k] *= c;
                nrm = Mk_[k];
                ++next.projection_active;
            }
            next.w_norms[k] = nrm;
        }
    }
    if (!all_finite(o, W_NORMS) || !std::isfinite(nb)) return StepStatus::nonfinite_result;
    // commit
    std::memcpy(next.tau, o + TAU, sizeof next.tau);
    std::memcpy(next.tau_pd, o + TAU_PD, sizeof next.tau_pd);
    std::memcpy(next.f_hat, o + F_HAT, sizeof next.f_hat);
    std::memcpy(next.alpha, o + ALPHA, sizeof next.alpha);
    std::memcpy(next.s, o + S, sizeof next.s);
    next.b_norm = nb;
    if (opt_.kind == Kind::adaptive) {
        std::swap(W_, W_next_);
        n_ = n;
    }
    next.n_rules = n_;
    out_ = next;
    has_prev_ = true;
    t_prev_ = t;
    return StepStatus::ok;
}

// ---- the state as bytes ---------------------------------------------------------------------------

namespace {

constexpr char kMagic[8] = {'F', 'N', 'N', 'C', 'T', 'R', 'L', '1'};

struct Header {
    char magic[8];
    std::uint32_t kind;
    std::uint32_t n_in;
    std::int64_t n_rules;
    std::uint32_t has_prev;
    std::uint32_t reserved;
    double t_prev;
    StepOutputs out;
};
static_assert(std::is_trivially_copyable<Header>::value, "memcpy-able");
static_assert(sizeof(Header) == 40 + sizeof(StepOutputs) && sizeof(StepOutputs) == 6 * 6 * 8 + 8 + 3 * 8,
              "no padding in the saved header");

std::size_t rule_bytes(int n_in) { return sizeof(double) * static_cast<std::size_t>(n_in + 1 + 6); }

}  // namespace

std::size_t Controller::saved_size() const { return sizeof(Header) + static_cast<std::size_t>(n_) * rule_bytes(n_in_); }

std::vector<unsigned char> Controller::save() const {
    std::vector<unsigned char> bytes(saved_size());
    Header h{};  // no padding bytes (checked below): every byte is defined
    std::memcpy(h.magic, kMagic, sizeof kMagic);
    h.kind = static_cast<std::uint32_t>(opt_.kind);
    h.n_in = static_cast<std::uint32_t>(n_in_);
    h.n_rules = n_;
    h.has_prev = has_prev_ ? 1u : 0u;
    h.t_prev = t_prev_;
    h.out = out_;
    std::memcpy(bytes.data(), &h, sizeof h);
    unsigned char* p = bytes.data() + sizeof h;
    for (std::int64_t j = 0; j < n_; ++j) {
        const std::size_t r = static_cast<std::size_t>(j);
        std::memcpy(p, &C_[r * kMaxInputs], sizeof(double) * static_cast<std::size_t>(n_in_));
        p += sizeof(double) * static_cast<std::size_t>(n_in_);
        std::memcpy(p, &inv_sig2_[r], sizeof(double));
        p += sizeof(double);
        std::memcpy(p, &W_[r * 6], sizeof(double) * 6);
        p += sizeof(double) * 6;
    }
    return bytes;
}

bool Controller::load(const unsigned char* bytes, std::size_t size, std::string& error) {
    Header h;
    if (size < sizeof h) {
        error = "controller state of " + std::to_string(size) + " bytes is shorter than its " +
                std::to_string(sizeof h) + "-byte header";
        return false;
    }
    std::memcpy(&h, bytes, sizeof h);
    if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0) {
        error = "not a controller state (magic)";
        return false;
    }
    if (h.kind != static_cast<std::uint32_t>(opt_.kind) || h.n_in != static_cast<std::uint32_t>(n_in_)) {
        error = "controller state of another kind or input set than the parameters say";
        return false;
    }
    if (h.n_rules < 0 || h.n_rules > opt_.max_rules || (opt_.kind == Kind::pd && h.n_rules != 0)) {
        error = "controller state with " + std::to_string(h.n_rules) + " rules (max_rules = " +
                std::to_string(opt_.max_rules) + ")";
        return false;
    }
    const std::size_t n = static_cast<std::size_t>(h.n_rules);
    if (size != sizeof h + n * rule_bytes(n_in_)) {
        error = "controller state of " + std::to_string(size) + " bytes, expected " +
                std::to_string(sizeof h + n * rule_bytes(n_in_)) + " for " + std::to_string(n) + " rules";
        return false;
    }
    const StepOutputs& so = h.out;
    const double* parts[] = {so.tau, so.tau_pd, so.f_hat, so.alpha, so.s, so.w_norms};
    bool finite = std::isfinite(h.t_prev) && std::isfinite(so.b_norm);
    for (const double* part : parts) finite = finite && all_finite(part, 6);
    if (!finite || so.n_rules != h.n_rules || so.rules_added < 0 || so.rules_added > 1 || so.projection_active < 0 ||
        so.projection_active > 6) {
        error = "controller state with non-finite or inconsistent outputs";
        return false;
    }
    const unsigned char* p = bytes + sizeof h;
    const std::size_t stride = rule_bytes(n_in_) / sizeof(double);
    for (std::size_t j = 0; j < n; ++j) {
        double row[kMaxInputs + 7];
        std::memcpy(row, p + j * rule_bytes(n_in_), rule_bytes(n_in_));
        if (!all_finite(row, static_cast<int>(stride)) || !(row[n_in_] > 0.0)) {
            error = "controller state: rule " + std::to_string(j + 1) + " is not finite or has a width <= 0";
            return false;
        }
    }
    // checked: apply
    grow_storage(n);
    for (std::size_t j = 0; j < n; ++j) {
        const unsigned char* r = p + j * rule_bytes(n_in_);
        std::memcpy(&C_[j * kMaxInputs], r, sizeof(double) * static_cast<std::size_t>(n_in_));
        std::memcpy(&inv_sig2_[j], r + sizeof(double) * static_cast<std::size_t>(n_in_), sizeof(double));
        std::memcpy(&W_[j * 6], r + sizeof(double) * static_cast<std::size_t>(n_in_ + 1), sizeof(double) * 6);
    }
    n_ = h.n_rules;
    has_prev_ = h.has_prev != 0;
    t_prev_ = h.t_prev;
    out_ = h.out;
    return true;
}

}  // namespace ctrl
