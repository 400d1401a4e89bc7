#include "plant_slave.hpp"

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <initializer_list>

#include "../fmicore/format.hpp"
#include "../fmicore/limits.hpp"

namespace auv6dof {
namespace {

const char* const kNu6[6] = {"u", "v", "w", "p", "q", "r"};
// a step whose sub-step reaches |nu_i| above this (SI) has diverged and is rolled back
constexpr double kDivergedSpeed = 1e3;

// every number of a message in the shortest form that reads back as the same double
std::string num(double x) { return fmicore::shortest(x); }

const std::string& name_of(unsigned vr) { return table().variables[vr].name; }

bool check_symmetric(const PlantState& s, unsigned base, int n, std::string& error) {
    double amax = 0.0;
    for (int k = 0; k < n * n; ++k) amax = std::fmax(amax, std::fabs(s.real[base + k]));
    for (int i = 0; i < n; ++i)
        for (int j = i + 1; j < n; ++j) {
            const double a = s.real[base + n * i + j], b = s.real[base + n * j + i];
            if (std::fabs(a - b) > 1e-9 * amax) {
                error = name_of(base + n * i + j) + " = " + num(a) + " and " + name_of(base + n * j + i) + " = " +
                        num(b) + " differ: the matrix must be symmetric (set both entries)";
                return false;
            }
        }
    return true;
}

auv::Inputs inputs_of(const PlantState& s) {
    auv::Inputs in;
    for (int i = 0; i < 6; ++i) in.tau(i) = s.real[vr::tau + i];
    in.v_c_n = auv::current_ned(s.real[vr::current_speed], s.real[vr::current_direction]);
    return in;
}

}  // namespace

PlantState start_state() {
    PlantState s;
    std::memset(&s, 0, sizeof s);
    for (const fmicore::Variable& v : table().variables) {
        if (v.type == fmicore::Type::Float64 && v.has_start()) s.real[v.vr] = v.start;
    }
    s.munk = table().variables[vr::munk].start != 0.0 ? 1u : 0u;
    s.q[0] = 1.0;
    return s;
}

auv::Parameters parameters_of(const PlantState& s) {
    auv::Parameters p;
    const double* r = s.real;
    p.m = r[vr::m];
    p.W = r[vr::W];
    p.B = r[vr::B];
    for (int i = 0; i < 3; ++i) {
        p.r_g(i) = r[vr::r_g + i];
        p.r_b(i) = r[vr::r_b + i];
        for (int j = 0; j < 3; ++j) p.I_o(i, j) = r[vr::I_o + 3 * i + j];
    }
    for (int i = 0; i < 6; ++i) {
        for (int j = 0; j < 6; ++j) p.M_A(i, j) = r[vr::M_A + 6 * i + j];
        p.D_0(i) = r[vr::D_0 + i];
        p.D_U(i) = r[vr::D_U + i];
        p.D_Q(i) = r[vr::D_Q + i];
    }
    p.munk = s.munk != 0;
    p.h_max = r[vr::h_max];
    return p;
}

bool validate(const PlantState& s, std::string& error) {
    const std::string prefix = "invalid parameter: ";
    for (const fmicore::Causality c : {fmicore::Causality::parameter, fmicore::Causality::input})
        for (const fmicore::Variable& v : table().variables)
            if (v.type == fmicore::Type::Float64 && v.causality == c && !std::isfinite(s.real[v.vr])) {
                error = (c == fmicore::Causality::input ? std::string("input ") : prefix) + v.name + " = " +
                        num(s.real[v.vr]) + " is not finite";
                return false;
            }
    if (!(s.real[vr::m] > 0.0)) {
        error = prefix + "m = " + num(s.real[vr::m]) + " kg must be > 0";
        return false;
    }
    for (unsigned k : {vr::W, vr::B})
        if (!(s.real[k] >= 0.0)) {
            error = prefix + name_of(k) + " = " + num(s.real[k]) + " N must be >= 0";
            return false;
        }
    for (int i = 0; i < 3; ++i) {
        const unsigned k = vr::I_o + 4 * static_cast<unsigned>(i);  // the diagonal: moments of inertia
        if (!(s.real[k] >= 0.0)) {
            error = prefix + name_of(k) + " = " + num(s.real[k]) + " kg.m2 must be >= 0 (a moment of inertia)";
            return false;
        }
    }
    if (!check_symmetric(s, vr::I_o, 3, error) || !check_symmetric(s, vr::M_A, 6, error)) {
        error = prefix + error;
        return false;
    }
    for (const unsigned block : {vr::D_0, vr::D_U, vr::D_Q})
        for (unsigned k = block; k < block + 6; ++k)
            if (!(s.real[k] >= 0.0)) {
                error = prefix + name_of(k) + " = " + num(s.real[k]) + " must be >= 0 (D must be passive)";
                return false;
            }
    if (!(s.real[vr::h_max] >= fmicore::kMinSubstep && s.real[vr::h_max] <= fmicore::kMaxSubstep)) {
        error = prefix + "h_max = " + num(s.real[vr::h_max]) + " s lies outside the sub-step limits [" +
                num(fmicore::kMinSubstep) + ", " + num(fmicore::kMaxSubstep) + "] s";
        return false;
    }
    if (!(std::fabs(s.real[vr::eta0 + 4]) < 0.5 * auv::pi)) {
        error = prefix + "eta0.theta = " + num(s.real[vr::eta0 + 4]) +
                " rad: |eta0.theta| must be < pi/2 (ZYX Euler angles are singular there)";
        return false;
    }
    if (s.munk > 1u) {
        error = prefix + "munk has an invalid value";
        return false;
    }
    const auv::Parameters p = parameters_of(s);
    const auv::Mat6 M = auv::rigid_body_mass(p) + p.M_A;
    Eigen::LLT<auv::Mat6> llt(0.5 * (M + M.transpose()));
    if (llt.info() != Eigen::Success) {
        error = prefix + "M = M_RB + M_A is not positive definite (check m, r_g, I_o and M_A)";
        return false;
    }
    return true;
}

PlantSlave::PlantSlave() : s_(start_state()) {}

void PlantSlave::set_float64(std::size_t index, double value) { s_.real[index] = value; }

void PlantSlave::set_boolean(std::size_t index, bool value) {
    if (index == vr::munk) s_.munk = value ? 1u : 0u;
}

double PlantSlave::get_float64(std::size_t index) const { return s_.real[index]; }

bool PlantSlave::get_boolean(std::size_t index) const { return index == vr::munk && s_.munk != 0; }

bool PlantSlave::refresh_initial_outputs(std::string& error) {
    if (!validate(s_, error)) {
        error = "outputs of Initialization Mode need valid parameters: " + error;
        return false;
    }
    const auv::Vehicle vehicle(parameters_of(s_));
    const double* e0 = s_.real + vr::eta0;
    const auv::Mat3 R = auv::rotation(auv::quaternion_zyx(e0[3], e0[4], e0[5]));
    auv::Vec6 nu;
    for (int i = 0; i < 6; ++i) nu(i) = s_.real[vr::nu0 + i];
    const auv::Vec6 nu_dot = vehicle.nu_dot(R, nu, inputs_of(s_));
    for (int i = 0; i < 6; ++i) {
        s_.real[vr::eta + i] = s_.real[vr::eta0 + i];
        s_.real[vr::nu + i] = s_.real[vr::nu0 + i];
        s_.real[vr::nu_dot + i] = nu_dot(i);
    }
    return true;
}

bool PlantSlave::exit_initialization(std::string& error) {
    if (!refresh_initial_outputs(error)) return false;
    const double* e0 = s_.real + vr::eta0;
    const auv::Vec4 q = auv::quaternion_zyx(e0[3], e0[4], e0[5]);
    for (int i = 0; i < 4; ++i) s_.q[i] = q(i);
    vehicle_.emplace(parameters_of(s_));
    return true;
}

bool PlantSlave::do_step(double t_c, double h, long n, std::string& error) {
    if (!vehicle_) {
        error = "internal: no vehicle";
        return false;
    }
    const auv::Vehicle& vehicle = *vehicle_;
    const auv::Inputs in = inputs_of(s_);
    auv::State x;
    for (int i = 0; i < 3; ++i) x.p(i) = s_.real[vr::eta + i];
    for (int i = 0; i < 4; ++i) x.q(i) = s_.q[i];
    for (int i = 0; i < 6; ++i) x.nu(i) = s_.real[vr::nu + i];
    double psi = s_.real[vr::eta + 5];

    const double dt = h / static_cast<double>(n);
    for (long i = 1; i <= n; ++i) {
        vehicle.rk4_step(x, dt, in);
        // divergence check after every sub-step: name the first offending component
        const char* bad = nullptr;
        double bad_value = 0.0;
        bool too_large = false;
        for (int k = 0; k < 6 && !bad; ++k)
            if (!std::isfinite(x.nu(k)) || std::fabs(x.nu(k)) > kDivergedSpeed) {
                bad = kNu6[k];
                bad_value = x.nu(k);
                too_large = std::isfinite(x.nu(k));
            }
        std::string name = bad ? std::string("nu.") + bad : std::string();
        for (int k = 0; k < 3 && name.empty(); ++k)
            if (!std::isfinite(x.p(k))) {
                name = name_of(vr::eta + k);
                bad_value = x.p(k);
            }
        for (int k = 0; k < 4 && name.empty(); ++k)
            if (!std::isfinite(x.q(k))) {
                name = "attitude quaternion q[" + std::to_string(k) + "]";
                bad_value = x.q(k);
            }
        if (!name.empty()) {
            const double t = t_c + static_cast<double>(i) * h / static_cast<double>(n);
            error = name + " = " + num(bad_value) + " at t = " + num(t) + " s" +
                    (too_large ? " (|nu_i| > " + num(kDivergedSpeed) + ")" : std::string()) + "; step rolled back";
            return false;
        }
        psi = auv::unwrap_near(auv::yaw_of(x.q), psi);
    }
    const auv::Mat3 R = auv::rotation(x.q);
    const auv::Vec3 euler = auv::euler_zyx(R);
    const auv::Vec6 nu_dot = vehicle.nu_dot(R, x.nu, in);
    for (int k = 0; k < 6; ++k)
        if (!std::isfinite(nu_dot(k))) {
            error = "nu_dot." + std::string(kNu6[k]) + " = " + num(nu_dot(k)) + " at t = " + num(t_c + h) +
                    " s; step rolled back";
            return false;
        }
    // commit
    for (int k = 0; k < 3; ++k) s_.real[vr::eta + k] = x.p(k);
    s_.real[vr::eta + 3] = euler(0);
    s_.real[vr::eta + 4] = euler(1);
    s_.real[vr::eta + 5] = psi;
    for (int k = 0; k < 4; ++k) s_.q[k] = x.q(k);
    for (int k = 0; k < 6; ++k) {
        s_.real[vr::nu + k] = x.nu(k);
        s_.real[vr::nu_dot + k] = nu_dot(k);
    }
    return true;
}

void PlantSlave::reset() {
    s_ = start_state();
    vehicle_.reset();
}

void PlantSlave::save_state(unsigned char* out) const { std::memcpy(out, &s_, sizeof s_); }

bool PlantSlave::load_state(const unsigned char* in, std::size_t size, bool initialized, std::string& error) {
    if (size != sizeof(PlantState)) {
        error = "a plant state has " + std::to_string(sizeof(PlantState)) + " bytes, this one " + std::to_string(size);
        return false;
    }
    PlantState s;
    std::memcpy(&s, in, sizeof s);
    if (s.munk > 1u) {
        error = "munk has an invalid value";
        return false;
    }
    for (unsigned k = 0; k < vr::n_real; ++k)  // outputs are not finite-checked before initialization
        if (!std::isfinite(s.real[k]) && (initialized || table().variables[k].causality != fmicore::Causality::output)) {
            error = name_of(k) + " is not finite";
            return false;
        }
    if (!initialized) {
        s_ = s;
        vehicle_.reset();
        return true;
    }
    if (!validate(s, error)) return false;
    const double qn = std::sqrt(s.q[0] * s.q[0] + s.q[1] * s.q[1] + s.q[2] * s.q[2] + s.q[3] * s.q[3]);
    if (!(std::fabs(qn - 1.0) < 1e-9)) {
        error = "attitude quaternion is not a unit quaternion";
        return false;
    }
    s_ = s;
    vehicle_.emplace(parameters_of(s_));
    return true;
}

}  // namespace auv6dof

namespace fmicore {

std::unique_ptr<Slave> create_slave() { return std::make_unique<auv6dof::PlantSlave>(); }

}  // namespace fmicore
