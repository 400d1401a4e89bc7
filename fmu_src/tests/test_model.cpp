// Native property checks of the model core (plant.md section 5); no FMI involved.
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "auv_model.hpp"

using namespace auv;

namespace {

int g_failures = 0;
int g_checks = 0;

#define CHECK(cond, ...)                                              \
    do {                                                              \
        ++g_checks;                                                   \
        if (!(cond)) {                                                \
            ++g_failures;                                             \
            std::printf("FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond); \
            std::printf(__VA_ARGS__);                                 \
            std::printf("\n");                                        \
        }                                                             \
    } while (0)

std::mt19937_64 rng(12345);
double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
Vec6 random_nu() {
    Vec6 v;
    for (int i = 0; i < 3; ++i) v(i) = uniform(-3.0, 3.0);
    for (int i = 3; i < 6; ++i) v(i) = uniform(-1.0, 1.0);
    return v;
}

State state_from(const Vec6& eta, const Vec6& nu) {
    State x;
    x.p = eta.head<3>();
    x.q = quaternion_zyx(eta(3), eta(4), eta(5));
    x.nu = nu;
    return x;
}

double total_energy(const Vehicle& v, const State& x) {
    return v.kinetic_energy(x.nu) + potential_energy(v.parameters(), x.p(2), rotation(x.q));
}

void test_mass_matrix() {
    const Vehicle v(Parameters::nps_auv2());
    const Mat6& M = v.M();
    CHECK((M - M.transpose()).cwiseAbs().maxCoeff() < 1e-12, "M not symmetric");
    Eigen::SelfAdjointEigenSolver<Mat6> es(M);
    const double lo = es.eigenvalues().minCoeff(), hi = es.eigenvalues().maxCoeff();
    CHECK(lo > 0.0, "M not positive definite: min eigenvalue %g", lo);
    CHECK(lo > 4.0e3 && lo < 4.4e3, "min eigenvalue %g, plant.md says about 4.2e3", lo);
    CHECK(hi > 4.8e4 && hi < 5.2e4, "max eigenvalue %g, plant.md says about 5.0e4", hi);
    CHECK((M * v.M_inv() - Mat6::Identity()).cwiseAbs().maxCoeff() < 1e-12, "M_inv is not the inverse");
    CHECK(std::fabs(M(3, 3) - 4181.0) < 1e-9 && std::fabs(M(4, 4) - 50022.0) < 1e-9, "M44 %g, M55 %g", M(3, 3), M(4, 4));
}

void test_coriolis_skew() {
    Parameters p = Parameters::nps_auv2();
    p.r_g = Vec3(0.05, -0.02, 0.061);  // exercise every block
    for (int k = 0; k < 200; ++k) {
        const Vec6 nu = random_nu();
        const Mat6 C_RB = coriolis_rb(p, nu);
        CHECK((C_RB + C_RB.transpose()).cwiseAbs().maxCoeff() < 1e-9, "C_RB not skew");
        CHECK(std::fabs(nu.dot(C_RB * nu)) < 1e-8 * (1.0 + nu.squaredNorm() * p.m), "nu'C_RB nu = %g", nu.dot(C_RB * nu));
        for (bool munk : {true, false}) {
            const Mat6 C_A = coriolis_added(p.M_A, nu, munk);
            CHECK((C_A + C_A.transpose()).cwiseAbs().maxCoeff() < 1e-9, "C_A (munk=%d) not skew", munk);
            CHECK(std::fabs(nu.dot(C_A * nu)) < 1e-7, "nu'C_A nu = %g (munk=%d)", nu.dot(C_A * nu), munk);
        }
        for (bool munk : {true, false}) {
            const Vec6 fast = coriolis_added_times(p.M_A, nu, munk);
            const Vec6 slow = coriolis_added(p.M_A, nu, munk) * nu;
            CHECK((fast - slow).cwiseAbs().maxCoeff() < 1e-9 * (1.0 + slow.cwiseAbs().maxCoeff()),
                  "C_A product without the matrix differs (munk=%d)", munk);
        }
        const Mat6 diff = coriolis_added(p.M_A, nu, true) - coriolis_added(p.M_A, nu, false);
        // only the Munk pairs differ: (1,5),(3,5),(1,6),(2,6) 1-based and mirrors
        int nonzero = 0;
        for (int i = 0; i < 6; ++i)
            for (int j = 0; j < 6; ++j)
                if (diff(i, j) != 0.0) {
                    ++nonzero;
                    const bool munk_entry = (i == 0 && j == 4) || (i == 4 && j == 0) || (i == 2 && j == 4) ||
                                            (i == 4 && j == 2) || (i == 0 && j == 5) || (i == 5 && j == 0) ||
                                            (i == 1 && j == 5) || (i == 5 && j == 1);
                    CHECK(munk_entry, "munk=false changes entry (%d,%d)", i + 1, j + 1);
                }
        CHECK(nonzero > 0 && nonzero <= 8, "%d entries differ", nonzero);
    }
    // the expanded C_RB nu in Vehicle::nu_dot equals the matrix product (via g = 0, D = 0, M_A = 0)
    Parameters q = p;
    q.M_A.setZero();
    q.D_0.setZero();
    q.D_U.setZero();
    q.D_Q.setZero();
    q.W = q.B = 0.0;
    const Vehicle v(q);
    for (int k = 0; k < 50; ++k) {
        const Vec6 nu = random_nu();
        const Mat3 R = rotation_zyx(uniform(-1, 1), uniform(-1, 1), uniform(-3, 3));
        const Vec6 expected = -v.M_inv() * (coriolis_rb(q, nu) * nu);
        const Vec6 got = v.nu_dot(R, nu, Inputs());
        CHECK((got - expected).cwiseAbs().maxCoeff() < 1e-12 * (1.0 + expected.cwiseAbs().maxCoeff()), "C_RB nu product");
    }
}

void test_energy_conserved() {
    Parameters p = Parameters::nps_auv2();
    p.D_0.setZero();
    p.D_U.setZero();
    p.D_Q.setZero();
    p.r_g = Vec3(0.01, -0.01, 0.061);
    for (bool munk : {false, true}) {
        p.munk = munk;
        const Vehicle v(p);
        Vec6 eta;
        eta << 0, 0, 5, 0.3, -0.2, 1.0;
        Vec6 nu;
        nu << 1.5, 0.3, -0.2, 0.1, -0.05, 0.2;
        State x = state_from(eta, nu);
        const double E0 = total_energy(v, x);
        double worst = 0.0;
        const double h = 0.002;
        for (int k = 0; k < 10000; ++k) {  // 20 s
            v.rk4_step(x, h, Inputs());
            worst = std::fmax(worst, std::fabs(total_energy(v, x) - E0));
        }
        std::printf("energy with D = 0 (munk=%d): E0 = %.6g J, max |E - E0| = %.3g J over 20 s\n", munk, E0, worst);
        CHECK(worst < 1e-10 * std::fabs(E0), "energy drift %g J of %g J (munk=%d)", worst, E0, munk);
    }
}

void test_kinetic_energy_decays() {
    Parameters p = Parameters::nps_auv2();
    p.W = p.B = 0.0;  // g = 0
    const Vehicle v(p);
    Vec6 eta;
    eta << 0, 0, 0, 0.2, 0.1, -0.5;
    Vec6 nu;
    nu << 2.0, -0.5, 0.4, 0.3, -0.2, 0.25;
    State x = state_from(eta, nu);
    double T = v.kinetic_energy(x.nu);
    const double T0 = T;
    bool monotone = true;
    for (int k = 0; k < 6000; ++k) {
        v.rk4_step(x, 0.01, Inputs());
        const double Tn = v.kinetic_energy(x.nu);
        if (!(Tn < T)) monotone = false;
        T = Tn;
    }
    CHECK(monotone, "kinetic energy not strictly decreasing");
    // surge has only the quadratic 55.4 u|u| (no linear floor), so it decays slowly
    CHECK(T < 0.5 * T0, "T(60 s) = %g of T0 = %g", T, T0);
}

void test_drift_with_current() {
    const Parameters p = Parameters::nps_auv2();  // W = B, level: g = 0
    const Vehicle v(p);
    Inputs in;
    in.v_c_n = current_ned(0.4, 50.0 * pi / 180.0);
    Vec6 eta;
    eta << 10, -3, 7, 0, 0, 0.7;
    const Mat3 R = rotation_zyx(0, 0, 0.7);
    Vec6 nu = Vec6::Zero();
    nu.head<3>() = R.transpose() * in.v_c_n;  // nu = nu_c
    const Vec6 nd = v.nu_dot(R, nu, in);
    CHECK(nd.cwiseAbs().maxCoeff() < 1e-12, "a vehicle moving with the water feels a force: |nu_dot| = %g",
          nd.cwiseAbs().maxCoeff());
    State x = state_from(eta, nu);
    for (int k = 0; k < 1000; ++k) v.rk4_step(x, 0.01, in);
    const Vec3 expected = eta.head<3>() + 10.0 * in.v_c_n;
    CHECK((x.p - expected).norm() < 1e-9, "drift position off by %g m", (x.p - expected).norm());
    CHECK((x.nu - nu).cwiseAbs().maxCoeff() < 1e-12, "velocity changed while drifting");
    // and with a current and the vehicle at rest in the water frame turned 90 deg, still no force
    in.v_c_n = current_ned(1.0, -2.0);
    nu.setZero();
    nu.head<3>() = R.transpose() * in.v_c_n;
    CHECK(v.nu_dot(R, nu, in).cwiseAbs().maxCoeff() < 1e-12, "force on a drifting vehicle");
}

void test_rotation() {
    for (int k = 0; k < 500; ++k) {
        const double phi = uniform(-pi, pi), theta = uniform(-0.5 * pi + 1e-3, 0.5 * pi - 1e-3), psi = uniform(-pi, pi);
        const Mat3 R = rotation_zyx(phi, theta, psi);
        CHECK((R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-14, "R not orthonormal");
        CHECK(std::fabs(R.determinant() - 1.0) < 1e-14, "det R = %g", R.determinant());
        const Vec4 q = quaternion_zyx(phi, theta, psi);
        CHECK(std::fabs(q.norm() - 1.0) < 1e-15, "|q| = %g", q.norm());
        const Mat3 Rq = rotation(q);
        CHECK((Rq - R).cwiseAbs().maxCoeff() < 1e-14, "R(q) != Rzyx");
        CHECK((Rq.transpose() * Rq - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-14, "R(q) not orthonormal");
        const Vec3 e = euler_zyx(Rq);
        CHECK(std::fabs(e(0) - phi) < 1e-9 && std::fabs(e(1) - theta) < 1e-9 && std::fabs(e(2) - psi) < 1e-9,
              "Euler round trip (%g %g %g) -> (%g %g %g)", phi, theta, psi, e(0), e(1), e(2));
        CHECK(std::fabs(yaw_of(2.5 * q) - e(2)) < 1e-12, "yaw_of %g vs %g", yaw_of(2.5 * q), e(2));
        // a non-unit quaternion gives the same rotation (normalized inside)
        CHECK((rotation(3.7 * q) - Rq).cwiseAbs().maxCoeff() < 1e-14, "R(s q) != R(q)");
    }
    // theta = +-90 deg: R is still a rotation and theta is reported at the bound
    const Mat3 R = rotation(quaternion_zyx(0.3, 0.5 * pi, 0.2));
    CHECK(std::fabs(euler_zyx(R)(1) - 0.5 * pi) < 1e-7, "theta at 90 deg = %g", euler_zyx(R)(1));
}

void test_quaternion_kinematics_through_90() {
    // pure pitch rate through theta = 90 deg: the quaternion passes, theta stays in [-pi/2, pi/2]
    Parameters p = Parameters::nps_auv2();
    p.W = p.B = 0.0;
    p.D_0.setZero();
    p.D_U.setZero();
    p.D_Q.setZero();
    p.r_g.setZero();
    p.I_o = Vec3(2038, 13587, 13587).asDiagonal();
    p.M_A = Vec6(579.9, 4196, 18312, 2143, 36435, 7287).asDiagonal();
    const Vehicle v(p);
    Vec6 nu = Vec6::Zero();
    nu(4) = 0.5;  // q: pitch up
    State x = state_from(Vec6::Zero(), nu);
    double max_theta = -1.0;
    for (int k = 0; k < 600; ++k) {  // 6 s: 3 rad
        v.rk4_step(x, 0.01, Inputs());
        const Vec3 e = euler_zyx(rotation(x.q));
        CHECK(std::isfinite(e(0)) && std::isfinite(e(1)) && std::isfinite(e(2)), "non-finite Euler angles");
        max_theta = std::fmax(max_theta, e(1));
    }
    CHECK(std::fabs(x.q.norm() - 1.0) < 1e-14, "|q| drifted");
    CHECK(max_theta > 0.5 * pi - 1e-3 && max_theta <= 0.5 * pi + 1e-12, "max theta %g", max_theta);
    CHECK(std::fabs(x.nu(4) - 0.5) < 1e-12, "pure pitch rate changed: %g", x.nu(4));
}

void test_psi_unwrap() {
    double psi_ref = 3.0;
    double prev = psi_ref;
    bool continuous = true;
    for (int k = 1; k <= 2000; ++k) {
        const double truth = 3.0 + 0.01 * k;   // past +pi and several whole turns
        const double wrapped = std::atan2(std::sin(truth), std::cos(truth));
        psi_ref = unwrap_near(wrapped, psi_ref);
        if (std::fabs(psi_ref - truth) > 1e-9 || std::fabs(psi_ref - prev) > 0.011) continuous = false;
        prev = psi_ref;
    }
    CHECK(continuous, "unwrapped psi not continuous upwards");
    psi_ref = -3.0;
    for (int k = 1; k <= 2000; ++k) {
        const double truth = -3.0 - 0.01 * k;  // past -pi
        psi_ref = unwrap_near(std::atan2(std::sin(truth), std::cos(truth)), psi_ref);
        if (std::fabs(psi_ref - truth) > 1e-9) continuous = false;
    }
    CHECK(continuous, "unwrapped psi not continuous downwards");
    CHECK(std::fabs(unwrap_near(-3.1, 3.1) - (2.0 * pi - 3.1)) < 1e-15, "branch near +pi");
    CHECK(unwrap_near(0.5, 0.4) == 0.5, "no change when already near");
}

void test_substeps() {
    CHECK(substeps(0.07, 0.01) == 7, "0.07/0.01 -> %ld", substeps(0.07, 0.01));
    CHECK(substeps(0.01, 0.01) == 1, "0.01/0.01 -> %ld", substeps(0.01, 0.01));
    CHECK(substeps(0.1, 0.01) == 10, "0.1/0.01 -> %ld", substeps(0.1, 0.01));
    CHECK(substeps(0.015, 0.01) == 2, "0.015/0.01 -> %ld", substeps(0.015, 0.01));
    CHECK(substeps(1e-6, 0.01) == 1, "tiny step -> %ld", substeps(1e-6, 0.01));
    CHECK(substeps(0.3, 0.1) == 3, "0.3/0.1 -> %ld", substeps(0.3, 0.1));
}

// Period of the small free oscillation of one angle (D = 0), from upward zero crossings.
double oscillation_period(int dof) {
    Parameters p = Parameters::nps_auv2();
    p.D_0.setZero();
    p.D_U.setZero();
    p.D_Q.setZero();
    const Vehicle v(p);
    Vec6 eta = Vec6::Zero();
    eta(dof) = 0.01;
    State x = state_from(eta, Vec6::Zero());
    std::vector<double> crossings;
    double prev = 0.01;
    const double h = 0.005;
    for (int k = 1; k <= 40000 && crossings.size() < 4; ++k) {
        v.rk4_step(x, h, Inputs());
        const double a = euler_zyx(rotation(x.q))(dof - 3);
        if (prev < 0.0 && a >= 0.0) crossings.push_back((k - 1) * h + h * (-prev) / (a - prev));
        prev = a;
    }
    if (crossings.size() < 2) return -1.0;
    return (crossings.back() - crossings.front()) / static_cast<double>(crossings.size() - 1);
}

void test_roll_pitch_periods() {
    const Parameters p = Parameters::nps_auv2();
    const Vehicle v(p);
    const double BG = p.r_g(2) - p.r_b(2);
    const double T_roll = 2.0 * pi * std::sqrt(v.M()(3, 3) / (p.W * BG));
    const double T_pitch = 2.0 * pi * std::sqrt(v.M()(4, 4) / (p.W * BG));
    std::printf("roll/pitch periods (formula of plant.md): %.3f s / %.3f s\n", T_roll, T_pitch);
    CHECK(std::fabs(T_roll - 7.1) < 0.05, "roll period %g s, plant.md: 7.1 s", T_roll);
    CHECK(std::fabs(T_pitch - 24.6) < 0.05, "pitch period %g s, plant.md: 24.6 s", T_pitch);
    const double sim_roll = oscillation_period(3), sim_pitch = oscillation_period(4);
    std::printf("roll/pitch periods (simulated, D = 0, 0.01 rad): %.3f s / %.3f s\n", sim_roll, sim_pitch);
    // the full coupled model (m S(r_g) and the M_A off-diagonals) shifts the periods a little
    CHECK(std::fabs(sim_roll - T_roll) < 0.05 * T_roll, "simulated roll period %g s", sim_roll);
    CHECK(std::fabs(sim_pitch - T_pitch) < 0.05 * T_pitch, "simulated pitch period %g s", sim_pitch);
}

void test_restoring_is_potential_gradient() {
    // g(eta) in {b}: the virtual work of a small body rotation equals the change of V
    Parameters p = Parameters::nps_auv2();
    p.W = 53400.0;
    p.B = 53000.0;
    p.r_g = Vec3(0.02, -0.01, 0.061);
    p.r_b = Vec3(-0.01, 0.0, 0.01);
    for (int k = 0; k < 50; ++k) {
        const Vec4 q = quaternion_zyx(uniform(-1, 1), uniform(-1, 1), uniform(-3, 3));
        const double z = uniform(-5, 5);
        const Vec6 g = restoring(p, rotation(q));
        for (int i = 0; i < 6; ++i) {
            Vec6 nu = Vec6::Zero();
            nu(i) = 1.0;
            const double eps = 1e-6;
            // move along nu for eps seconds (first order)
            const Mat3 R = rotation(q);
            const Vec3 dp = R * nu.head<3>() * eps;
            const Vec4 dq = 0.5 * eps * Vec4(-q(1) * nu(3) - q(2) * nu(4) - q(3) * nu(5),
                                             q(0) * nu(3) - q(3) * nu(4) + q(2) * nu(5),
                                             q(3) * nu(3) + q(0) * nu(4) - q(1) * nu(5),
                                             -q(2) * nu(3) + q(1) * nu(4) + q(0) * nu(5));
            const double dV = potential_energy(p, z + dp(2), rotation(q + dq)) -
                              potential_energy(p, z - dp(2), rotation(q - dq));
            CHECK(std::fabs(dV / (2.0 * eps) - g(i)) < 1e-4 * (1.0 + std::fabs(g(i))), "dV/ds %g vs g_%d %g",
                  dV / (2.0 * eps), i + 1, g(i));
        }
    }
}

}  // namespace

int main() {
    const std::vector<std::pair<const char*, std::function<void()>>> tests = {
        {"mass_matrix", test_mass_matrix},
        {"coriolis_skew", test_coriolis_skew},
        {"energy_conserved", test_energy_conserved},
        {"kinetic_energy_decays", test_kinetic_energy_decays},
        {"drift_with_current", test_drift_with_current},
        {"rotation", test_rotation},
        {"quaternion_through_90", test_quaternion_kinematics_through_90},
        {"psi_unwrap", test_psi_unwrap},
        {"substeps", test_substeps},
        {"roll_pitch_periods", test_roll_pitch_periods},
        {"restoring_gradient", test_restoring_is_potential_gradient},
    };
    for (const auto& t : tests) {
        const int before = g_failures;
        t.second();
        std::printf("%s %s\n", g_failures == before ? "ok  " : "FAIL", t.first);
    }
    std::printf("%d checks, %d failures\n", g_checks, g_failures);
    return g_failures == 0 ? 0 : 1;
}
