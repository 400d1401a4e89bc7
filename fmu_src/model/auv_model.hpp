// 6-DOF AUV model in Fossen form (Fossen 2021, Handbook of Marine Craft Hydrodynamics and Motion
// Control, 2nd ed.). Pure Eigen: no FMI types. Frames: NED {n}, body {b} (x fwd, y stbd, z down),
// origin CO. eta = [x y z phi theta psi], nu = [u v w p q r], tau = [X Y Z K M N].
#pragma once

#include <Eigen/Dense>

namespace auv {

constexpr double pi = 3.14159265358979323846;

using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3 = Eigen::Matrix3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;

/// Vehicle parameters (SI units). Defaults: NPS AUV II (Healey & Lienard 1993) in Fossen form,
/// dimensional with rho = 1025 kg/m3, L = 5.3 m; see fmu_src/README.md for every source.
struct Parameters {
    double m = 5443.4;            ///< mass [kg]
    double W = 53400.0;           ///< weight [N]
    double B = 53400.0;           ///< buoyancy [N]
    Vec3 r_g{0.0, 0.0, 0.061};    ///< CG w.r.t. CO in {b} [m]
    Vec3 r_b{0.0, 0.0, 0.0};      ///< CB w.r.t. CO in {b} [m]
    Mat3 I_o;                     ///< inertia tensor about CO [kg m2]
    Mat6 M_A;                     ///< added mass (symmetric) [kg | kg m | kg m2]
    Vec6 D_0;                     ///< linear damping floor [kg/s | kg m2/s]
    Vec6 D_U;                     ///< speed-proportional damping, times |u_r| [kg/m | kg m]
    Vec6 D_Q;                     ///< quadratic damping, times |nu_r,i| [kg/m | kg m2]
    bool munk = false;            ///< keep the Munk pairs of C_A
    double h_max = 0.01;          ///< largest RK4 sub-step [s]

    /// The NPS AUV II defaults of plant.md section 2.
    static Parameters nps_auv2();
};

/// Skew-symmetric matrix with S(a) b = a x b.
Mat3 skew(const Vec3& a);

/// Rotation {b} -> {n} from a quaternion q = [eta, eps1, eps2, eps3] (normalized inside).
Mat3 rotation(const Vec4& q);
/// R = Rz(psi) Ry(theta) Rx(phi).
Mat3 rotation_zyx(double phi, double theta, double psi);
/// Unit quaternion of the ZYX Euler angles.
Vec4 quaternion_zyx(double phi, double theta, double psi);
/// Yaw angle psi = atan2(R21, R11) of R(q) in (-pi, pi] (q need not be normalized).
double yaw_of(const Vec4& q);
/// ZYX Euler angles from R: theta in [-pi/2, pi/2], phi in (-pi, pi], psi in (-pi, pi].
Vec3 euler_zyx(const Mat3& R);
/// The branch of the angle psi (any value) nearest to psi_ref.
double unwrap_near(double psi, double psi_ref);

/// M_RB = [[m I, -m S(r_g)], [m S(r_g), I_o]] (Fossen 2021, eq. 3.44).
Mat6 rigid_body_mass(const Parameters& p);
/// C_RB(nu), linear-velocity-independent form (Fossen 2021, eq. 3.63).
Mat6 coriolis_rb(const Parameters& p, const Vec6& nu);
/// C_A(nu_r), Kirchhoff form of the symmetric M_A (Fossen 2021, eq. 6.43); when munk is false the
/// symmetric Munk pairs (1,5),(3,5),(1,6),(2,6) (1-based) are set to 0.
Mat6 coriolis_added(const Mat6& M_A, const Vec6& nu_r, bool munk);
/// C_A(nu_r) nu_r computed without forming the matrix (the same product as coriolis_added).
Vec6 coriolis_added_times(const Mat6& M_A, const Vec6& nu_r, bool munk);
/// D(nu_r) = diag(D_0) + |u_r| diag(D_U) + diag(D_Q .* |nu_r|).
Vec6 damping_diagonal(const Parameters& p, const Vec6& nu_r);
/// g(eta) with R = R(Theta); uses only the third row of R (Fossen 2021, eq. 4.6).
Vec6 restoring(const Parameters& p, const Mat3& R);
/// Potential energy V(eta) = -(W - B) z - (W r_g - B r_b) . (R^T e3), so that g = dV/d(eta) in {b}.
double potential_energy(const Parameters& p, double z, const Mat3& R);

/// Continuous state: position in {n}, attitude quaternion, body velocity.
struct State {
    Vec3 p = Vec3::Zero();
    Vec4 q = Vec4(1.0, 0.0, 0.0, 0.0);
    Vec6 nu = Vec6::Zero();
};

/// Inputs held over a communication step.
struct Inputs {
    Vec6 tau = Vec6::Zero();     ///< generalized force in {b} [N, N m]
    Vec3 v_c_n = Vec3::Zero();   ///< current velocity in {n} [m/s]
};

/// Current velocity in {n}: V_c [cos beta_c, sin beta_c, 0] (beta_c: direction the water flows to).
Vec3 current_ned(double speed, double direction);

/// A vehicle with its constant mass matrix factored once.
class Vehicle {
public:
    /// Precondition: parameters validated (M symmetric positive definite).
    explicit Vehicle(const Parameters& p);

    const Parameters& parameters() const { return p_; }
    const Mat6& M() const { return M_; }
    const Mat6& M_inv() const { return M_inv_; }

    /// nu_dot from (M_RB + M_A) nu_dot = tau - C_RB nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g + M_A nu_c_dot.
    Vec6 nu_dot(const Mat3& R, const Vec6& nu, const Inputs& in) const;
    struct Derivative {
        Vec3 p_dot;
        Vec4 q_dot;
        Vec6 nu_dot;
    };
    Derivative rhs(const State& x, const Inputs& in) const;

    /// One classic RK4 step of length dt; the quaternion is normalized at the end.
    void rk4_step(State& x, double dt, const Inputs& in) const;

    /// Kinetic energy 1/2 nu' M nu [J].
    double kinetic_energy(const Vec6& nu) const { return 0.5 * nu.dot(M_ * nu); }

private:
    Parameters p_;
    Mat6 M_;
    Mat6 M_inv_;
};

/// Number of RK4 sub-steps for a communication step h: max(1, ceil((h/h_max)(1 - 1e-12))).
long substeps(double h, double h_max);

}  // namespace auv
