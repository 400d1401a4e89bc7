#include "auv_model.hpp"

#include <cmath>

namespace auv {

Parameters Parameters::nps_auv2() {
    Parameters p;
    p.I_o << 2038.0, 13.58, 13.58,
             13.58, 13587.0, 13.58,
             13.58, 13.58, 13587.0;
    p.M_A.setZero();
    const double diag[6] = {579.9, 4196.0, 18312.0, 2143.0, 36435.0, 7287.0};
    for (int i = 0; i < 6; ++i) p.M_A(i, i) = diag[i];
    // 1-based pairs [2,4], [2,6], [3,5], [4,6]
    p.M_A(1, 3) = p.M_A(3, 1) = -48.5;
    p.M_A(1, 5) = p.M_A(5, 1) = -485.3;
    p.M_A(2, 4) = p.M_A(4, 2) = 2749.8;
    p.M_A(3, 5) = p.M_A(5, 3) = 72.9;
    p.D_U << 0.0, 1440.0, 4319.0, 4448.0, 27498.0, 6470.0;
    p.D_Q << 55.4, 720.0, 864.0, 0.0, 4019.0, 3349.0;
    p.D_0 << 0.0, 288.0, 864.0, 890.0, 5500.0, 1294.0;
    return p;
}

Mat3 skew(const Vec3& a) {
    Mat3 S;
    S << 0.0, -a(2), a(1),
         a(2), 0.0, -a(0),
         -a(1), a(0), 0.0;
    return S;
}

Mat3 rotation(const Vec4& q_in) {
    const Vec4 q = q_in / q_in.norm();
    const double w = q(0), x = q(1), y = q(2), z = q(3);
    Mat3 R;
    R << 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
         2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
         2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y);
    return R;
}

Mat3 rotation_zyx(double phi, double theta, double psi) {
    const double cf = std::cos(phi), sf = std::sin(phi);
    const double ct = std::cos(theta), st = std::sin(theta);
    const double cp = std::cos(psi), sp = std::sin(psi);
    Mat3 R;
    R << cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st,
         sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf,
         -st, ct * sf, ct * cf;
    return R;
}

Vec4 quaternion_zyx(double phi, double theta, double psi) {
    const double cf = std::cos(0.5 * phi), sf = std::sin(0.5 * phi);
    const double ct = std::cos(0.5 * theta), st = std::sin(0.5 * theta);
    const double cp = std::cos(0.5 * psi), sp = std::sin(0.5 * psi);
    // q = q_z(psi) * q_y(theta) * q_x(phi)
    Vec4 q(cp * ct * cf + sp * st * sf,
           cp * ct * sf - sp * st * cf,
           cp * st * cf + sp * ct * sf,
           sp * ct * cf - cp * st * sf);
    return q / q.norm();
}

Vec3 euler_zyx(const Mat3& R) {
    const double theta = std::atan2(-R(2, 0), std::sqrt(R(2, 1) * R(2, 1) + R(2, 2) * R(2, 2)));
    const double phi = std::atan2(R(2, 1), R(2, 2));
    const double psi = std::atan2(R(1, 0), R(0, 0));
    return Vec3(phi, theta, psi);
}

double yaw_of(const Vec4& q) {
    // R21 = 2(xy + zw), R11 = 1 - 2(y^2 + z^2) for a unit quaternion; scale-free form:
    const double n2 = q.squaredNorm();
    return std::atan2(2.0 * (q(1) * q(2) + q(3) * q(0)), n2 - 2.0 * (q(2) * q(2) + q(3) * q(3)));
}

double unwrap_near(double psi, double psi_ref) {
    const double two_pi = 2.0 * pi;
    return psi + two_pi * std::round((psi_ref - psi) / two_pi);
}

Mat6 rigid_body_mass(const Parameters& p) {
    Mat6 M;
    const Mat3 mS = p.m * skew(p.r_g);
    M.topLeftCorner<3, 3>() = p.m * Mat3::Identity();
    M.topRightCorner<3, 3>() = -mS;
    M.bottomLeftCorner<3, 3>() = mS;
    M.bottomRightCorner<3, 3>() = p.I_o;
    return M;
}

Mat6 coriolis_rb(const Parameters& p, const Vec6& nu) {
    const Vec3 nu2 = nu.tail<3>();
    const Mat3 S2 = skew(nu2);
    const Mat3 Sg = skew(p.r_g);
    Mat6 C;
    C.topLeftCorner<3, 3>() = p.m * S2;
    C.topRightCorner<3, 3>() = -p.m * S2 * Sg;
    C.bottomLeftCorner<3, 3>() = p.m * Sg * S2;
    C.bottomRightCorner<3, 3>() = -skew(p.I_o * nu2);
    return C;
}

Mat6 coriolis_added(const Mat6& M_A, const Vec6& nu_r, bool munk) {
    const Vec3 a = M_A.topLeftCorner<3, 3>() * nu_r.head<3>() + M_A.topRightCorner<3, 3>() * nu_r.tail<3>();
    const Vec3 b = M_A.bottomLeftCorner<3, 3>() * nu_r.head<3>() + M_A.bottomRightCorner<3, 3>() * nu_r.tail<3>();
    Mat6 C;
    const Mat3 Sa = skew(a);
    C.topLeftCorner<3, 3>().setZero();
    C.topRightCorner<3, 3>() = -Sa;
    C.bottomLeftCorner<3, 3>() = -Sa;
    C.bottomRightCorner<3, 3>() = -skew(b);
    if (!munk) {
        // 1-based pairs (1,5), (3,5), (1,6), (2,6) and their mirrors
        C(0, 4) = C(4, 0) = 0.0;
        C(2, 4) = C(4, 2) = 0.0;
        C(0, 5) = C(5, 0) = 0.0;
        C(1, 5) = C(5, 1) = 0.0;
    }
    return C;
}

Vec6 damping_diagonal(const Parameters& p, const Vec6& nu_r) {
    return p.D_0 + std::abs(nu_r(0)) * p.D_U + p.D_Q.cwiseProduct(nu_r.cwiseAbs());
}

Vec6 restoring(const Parameters& p, const Mat3& R) {
    // R^T e3 = [-s(theta), c(theta)s(phi), c(theta)c(phi)]: the third row of R.
    const Vec3 k = R.row(2).transpose();
    const Vec3 f_g = p.W * k;    // weight in {b}
    const Vec3 f_b = -p.B * k;   // buoyancy in {b}
    Vec6 g;
    g.head<3>() = -(f_g + f_b);
    g.tail<3>() = -(p.r_g.cross(f_g) + p.r_b.cross(f_b));
    return g;
}

double potential_energy(const Parameters& p, double z, const Mat3& R) {
    const Vec3 k = R.row(2).transpose();
    return -(p.W - p.B) * z - (p.W * p.r_g - p.B * p.r_b).dot(k);
}

Vec3 current_ned(double speed, double direction) {
    return Vec3(speed * std::cos(direction), speed * std::sin(direction), 0.0);
}

Vehicle::Vehicle(const Parameters& p) : p_(p) {
    M_ = rigid_body_mass(p_) + p_.M_A;
    M_inv_ = M_.llt().solve(Mat6::Identity());
}

Vec6 coriolis_added_times(const Mat6& M_A, const Vec6& nu_r, bool munk) {
    // C_A(nu_r) nu_r = [-a x nu_r2; -a x nu_r1 - b x nu_r2] with [a; b] = M_A nu_r, then the
    // Munk entries removed when munk is false (entries of -S(a), 0-based):
    // (0,4) = a_z, (0,5) = -a_y, (1,5) = a_x, (2,4) = -a_x, (4,0) = -a_z, (4,2) = a_x, (5,0) = a_y, (5,1) = -a_x
    const Vec6 ab = M_A * nu_r;
    const Vec3 a = ab.head<3>(), b = ab.tail<3>();
    const Vec3 v1 = nu_r.head<3>(), v2 = nu_r.tail<3>();
    Vec6 out;
    out.head<3>() = -a.cross(v2);
    out.tail<3>() = -a.cross(v1) - b.cross(v2);
    if (!munk) {
        out(0) -= a(2) * nu_r(4) - a(1) * nu_r(5);
        out(1) -= a(0) * nu_r(5);
        out(2) -= -a(0) * nu_r(4);
        out(4) -= -a(2) * nu_r(0) + a(0) * nu_r(2);
        out(5) -= a(1) * nu_r(0) - a(0) * nu_r(1);
    }
    return out;
}

Vec6 Vehicle::nu_dot(const Mat3& R, const Vec6& nu, const Inputs& in) const {
    const Vec3 v_c_b = R.transpose() * in.v_c_n;
    const Vec3 v1 = nu.head<3>();
    const Vec3 w = nu.tail<3>();
    Vec6 nu_r = nu;
    nu_r.head<3>() -= v_c_b;
    const Vec3 v_c_dot = -w.cross(v_c_b);  // linear part of nu_c_dot; the angular part is 0

    // C_RB(nu) nu, expanded from the matrix form: [m S(w) v1 - m S(w) S(r_g) w;
    //                                              m S(r_g) S(w) v1 - S(I_o w) w]
    Vec6 c_rb;
    const double m = p_.m;
    c_rb.head<3>() = m * w.cross(v1) - m * w.cross(p_.r_g.cross(w));
    c_rb.tail<3>() = m * p_.r_g.cross(w.cross(v1)) - (p_.I_o * w).cross(w);

    const Vec6 c_a = coriolis_added_times(p_.M_A, nu_r, p_.munk);
    const Vec6 d = damping_diagonal(p_, nu_r).cwiseProduct(nu_r);
    const Vec6 g = restoring(p_, R);
    const Vec6 rhs = in.tau - c_rb - c_a - d - g + p_.M_A.leftCols<3>() * v_c_dot;
    return M_inv_ * rhs;
}

Vehicle::Derivative Vehicle::rhs(const State& x, const Inputs& in) const {
    const Mat3 R = rotation(x.q);
    Derivative d;
    d.p_dot = R * x.nu.head<3>();
    const double w = x.q(0), e1 = x.q(1), e2 = x.q(2), e3 = x.q(3);
    const double p = x.nu(3), q = x.nu(4), r = x.nu(5);
    d.q_dot << 0.5 * (-e1 * p - e2 * q - e3 * r),
               0.5 * (w * p - e3 * q + e2 * r),
               0.5 * (e3 * p + w * q - e1 * r),
               0.5 * (-e2 * p + e1 * q + w * r);
    d.nu_dot = nu_dot(R, x.nu, in);
    return d;
}

void Vehicle::rk4_step(State& x, double dt, const Inputs& in) const {
    const Derivative k1 = rhs(x, in);
    State s;
    const double h2 = 0.5 * dt;
    s.p = x.p + h2 * k1.p_dot;
    s.q = x.q + h2 * k1.q_dot;
    s.nu = x.nu + h2 * k1.nu_dot;
    const Derivative k2 = rhs(s, in);
    s.p = x.p + h2 * k2.p_dot;
    s.q = x.q + h2 * k2.q_dot;
    s.nu = x.nu + h2 * k2.nu_dot;
    const Derivative k3 = rhs(s, in);
    s.p = x.p + dt * k3.p_dot;
    s.q = x.q + dt * k3.q_dot;
    s.nu = x.nu + dt * k3.nu_dot;
    const Derivative k4 = rhs(s, in);
    const double h6 = dt / 6.0;
    x.p += h6 * (k1.p_dot + 2.0 * k2.p_dot + 2.0 * k3.p_dot + k4.p_dot);
    x.q += h6 * (k1.q_dot + 2.0 * k2.q_dot + 2.0 * k3.q_dot + k4.q_dot);
    x.nu += h6 * (k1.nu_dot + 2.0 * k2.nu_dot + 2.0 * k3.nu_dot + k4.nu_dot);
    x.q /= x.q.norm();
}

long substeps(double h, double h_max) {
    const double n = std::ceil((h / h_max) * (1.0 - 1e-12));
    return n < 1.0 ? 1L : static_cast<long>(n);
}

}  // namespace auv
