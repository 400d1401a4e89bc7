#include "mission.hpp"

#include <algorithm>
#include <cmath>

#include "../fmicore/format.hpp"

namespace mission {
namespace {

constexpr double kPi = 3.141592653589793;
constexpr double kTol = 1e-9;  // [m] geometric tolerance for "fits exactly" (cosim.trajectories._TOL)
constexpr int LINE = 0, HARC = 1, VARC = 2;

// every number of a message in the shortest form that reads back as the same double (which is
// also what Python's repr writes, up to the choice of fixed or scientific notation)
std::string g(double x) { return fmicore::shortest(x); }

bool check_positive(const char* key, double v, std::string& error) {
    if (!std::isfinite(v) || v <= 0.0) {
        error = std::string(key) + ": must be a finite number > 0, got " + g(v);
        return false;
    }
    if (v > kMaxExtent) {
        error = std::string(key) + ": must be <= " + g(kMaxExtent) + " (MAX_EXTENT_M), got " + g(v);
        return false;
    }
    return true;
}

bool check_nonnegative(const char* key, double v, std::string& error) {
    if (!std::isfinite(v) || v < 0.0) {
        error = std::string(key) + ": must be a finite number >= 0, got " + g(v);
        return false;
    }
    if (v > kMaxExtent) {
        error = std::string(key) + ": must be <= " + g(kMaxExtent) + " (MAX_EXTENT_M), got " + g(v);
        return false;
    }
    return true;
}

bool check_count(const char* key, std::int64_t v, std::string& error) {
    if (v < 1) {
        error = std::string(key) + ": must be an integer >= 1, got " + std::to_string(v);
        return false;
    }
    return true;
}

bool check_waypoints(const char* key, std::int64_t per_lap, std::int64_t laps, std::string& error) {
    const double total = static_cast<double>(per_lap) * static_cast<double>(laps);
    if (total > static_cast<double>(kMaxWaypoints)) {
        error = std::string(key) + ": " + std::to_string(per_lap) + " waypoints x " + std::to_string(laps) +
                " lap(s) = " + fmicore::integer(total) + " waypoints; the limit is " + std::to_string(kMaxWaypoints) +
                " (MAX_WAYPOINTS)";
        return false;
    }
    return true;
}

// Python's float modulo: the result has the sign of the divisor.
double py_mod(double a, double b) {
    double m = std::fmod(a, b);
    if (m != 0.0) {
        if ((b < 0.0) != (m < 0.0)) m += b;
    } else {
        m = std::copysign(0.0, b);
    }
    return m;
}

double wrap(double a) { return py_mod(a + kPi, 2.0 * kPi) - kPi; }

struct P3 {
    double x, y, z;
};

// A segment: kind, length and the parameters of cosim.trajectories' tuples
//   line: x0, y0, z0, dx, dy, dz, psi;  harc: cx, cy, z, R, k, psi0;  varc: x0, y0, z0, psi_h, gamma0, Rv, k
struct Seg {
    int kind;
    double length;
    double p[7];
};

void eval_segment(const Seg& seg, double sigma, double U, double* o) {
    for (int c = 0; c < 18; ++c) o[c] = 0.0;
    const double* p = seg.p;
    if (seg.kind == LINE) {
        o[0] = p[0] + p[3] * sigma;
        o[1] = p[1] + p[4] * sigma;
        o[2] = p[2] + p[5] * sigma;
        o[5] = p[6];
        o[6] = U * p[3];
        o[7] = U * p[4];
        o[8] = U * p[5];
    } else if (seg.kind == HARC) {
        const double R = p[3], k = p[4];
        const double psi = p[5] + k * sigma / R;
        const double sn = std::sin(psi), cs = std::cos(psi);
        const double a = k * U * U / R;
        o[0] = p[0] + R * k * sn;
        o[1] = p[1] - R * k * cs;
        o[2] = p[2];
        o[5] = psi;
        o[6] = U * cs;
        o[7] = U * sn;
        o[11] = k * U / R;
        o[12] = -a * sn;
        o[13] = a * cs;
    } else {
        const double psi_h = p[3], g0 = p[4], Rv = p[5], k = p[6];
        const double gm = g0 + k * sigma / Rv;
        const double sg = std::sin(gm), cg = std::cos(gm);
        const double ch = std::cos(psi_h), sh = std::sin(psi_h);
        const double along = k * Rv * (sg - std::sin(g0));
        const double a = k * U * U / Rv;
        o[0] = p[0] + along * ch;
        o[1] = p[1] + along * sh;
        o[2] = p[2] - k * Rv * (cg - std::cos(g0));
        o[5] = psi_h;
        o[6] = U * cg * ch;
        o[7] = U * cg * sh;
        o[8] = U * sg;
        o[12] = -a * sg * ch;
        o[13] = -a * sg * sh;
        o[14] = a * cg;
    }
}

void segment_end(const Seg& seg, P3& pos, double& psi) {
    double o[18];
    eval_segment(seg, seg.length, 1.0, o);
    pos = {o[0], o[1], o[2]};
    psi = o[5];
}

class Builder {
public:
    std::vector<Seg> segs;

    void line(const P3& a, const P3& b, double psi) {
        const double dx = b.x - a.x, dy = b.y - a.y, dz = b.z - a.z;
        const double length = std::sqrt(dx * dx + dy * dy + dz * dz);
        if (length <= kTol) return;
        segs.push_back({LINE, length, {a.x, a.y, a.z, dx / length, dy / length, dz / length, psi}});
    }
    void harc(const P3& a, double psi0, double theta, double R) {
        const double k = theta > 0 ? 1.0 : -1.0;
        const double cx = a.x - R * k * std::sin(psi0);
        const double cy = a.y + R * k * std::cos(psi0);
        segs.push_back({HARC, R * std::fabs(theta), {cx, cy, a.z, R, k, psi0, 0.0}});
    }
    void varc(const P3& a, double psi_h, double gamma0, double dgamma, double Rv) {
        const double k = dgamma > 0 ? 1.0 : -1.0;
        segs.push_back({VARC, Rv * std::fabs(dgamma), {a.x, a.y, a.z, psi_h, gamma0, Rv, k}});
    }
};

// cosim.trajectories._vertical_profile: flight-path angle and sloped-line length of a
// level -> arc -> line -> arc -> level profile.
bool vertical_profile(double H, double dz, double Rv, double& gamma, double& line, std::string& error) {
    const double D = std::fabs(dz);
    const double A = std::hypot(H, 2.0 * Rv - D);
    const std::string msg = "vertical_radius: " + g(Rv) + " m is too large for a depth change of " + g(D) +
                            " m over " + g(H) + " m of straight leg";
    if (2.0 * Rv > A * (1.0 + 1e-12)) {
        error = msg;
        return false;
    }
    gamma = std::asin(std::min(1.0, 2.0 * Rv / A)) - std::atan2(2.0 * Rv - D, H);
    line = (H - 2.0 * Rv * std::sin(gamma)) / std::cos(gamma);
    if (!(0.0 < gamma && gamma < 0.5 * kPi) || line < -kTol) {
        error = msg;
        return false;
    }
    line = std::max(line, 0.0);
    return true;
}

bool build_lap(const PathOptions& o, const std::vector<P3>& W, bool closed, std::vector<Seg>& lap, double& lap_turn,
               std::string& error) {
    const std::size_t n = W.size();
    const std::size_t n_legs = closed ? n : n - 1;
    std::vector<double> psi_leg(n_legs);
    for (std::size_t i = 0; i < n_legs; ++i) {
        const P3& a = W[i];
        const P3& b = W[(i + 1) % n];
        const double dx = b.x - a.x, dy = b.y - a.y;
        if (std::hypot(dx, dy) <= kTol) {
            error = "waypoints: leg " + std::to_string(i) + " has no horizontal length";
            return false;
        }
        psi_leg[i] = std::atan2(dy, dx);
    }
    std::vector<double> theta(n_legs, 0.0);
    for (std::size_t i = 0; i < n_legs; ++i)
        if (i > 0 || closed) theta[i] = wrap(psi_leg[i] - psi_leg[(i + n_legs - 1) % n_legs]);
    std::vector<double> psi_u{psi_leg[0]};
    for (std::size_t i = 1; i < n_legs; ++i) psi_u.push_back(psi_u.back() + theta[i]);
    lap_turn = psi_u.back() - psi_u.front() + (closed ? theta[0] : 0.0);

    Builder b;
    if (o.corners == Corners::sharp) {
        for (std::size_t i = 0; i < n_legs; ++i) b.line(W[i], W[(i + 1) % n], psi_u[i]);
        lap = b.segs;
        return true;
    }
    const double R = o.radius;
    const bool has_vr = o.kind == PathKind::path3d;
    std::vector<double> tan_len(n_legs);
    for (std::size_t i = 0; i < n_legs; ++i) {
        if (std::fabs(theta[i]) >= kPi - 1e-9) {
            error = "waypoints: corner " + std::to_string(i) + " reverses the path; it cannot be rounded";
            return false;
        }
        tan_len[i] = R * std::tan(0.5 * std::fabs(theta[i]));
    }
    for (std::size_t i = 0; i < n_legs; ++i) {
        const P3& a = W[i];
        const P3& c = W[(i + 1) % n];
        const bool joined = closed || i + 1 < n_legs;
        const double t_start = tan_len[i];
        const double t_end = joined ? tan_len[(i + 1) % n_legs] : 0.0;
        const double L = std::hypot(c.x - a.x, c.y - a.y);
        if (t_start + t_end > L + kTol) {
            error = "radius: " + g(R) + " m is too large: the corner arcs need " + g(t_start + t_end) + " m of the " +
                    g(L) + " m leg " + std::to_string(i);
            return false;
        }
        const double ux = std::cos(psi_leg[i]), uy = std::sin(psi_leg[i]);
        const P3 p0{a.x + t_start * ux, a.y + t_start * uy, a.z + t_start * 0.0};
        const P3 p1{c.x - t_end * ux, c.y - t_end * uy, c.z - t_end * 0.0};
        const double H = std::max(L - t_start - t_end, 0.0);
        const double dz = c.z - a.z;
        if (std::fabs(dz) <= kTol) {
            b.line(p0, {p1.x, p1.y, a.z}, psi_u[i]);
        } else {
            if (H <= kTol || !has_vr) {
                error = "radius: no straight part left on leg " + std::to_string(i) + " for its depth change";
                return false;
            }
            double gamma = 0.0, line = 0.0;
            if (!vertical_profile(H, dz, o.vertical_radius, gamma, line, error)) return false;
            const double sgn = dz > 0 ? 1.0 : -1.0;
            b.varc(p0, psi_u[i], 0.0, sgn * gamma, o.vertical_radius);
            P3 q0;
            double unused;
            segment_end(b.segs.back(), q0, unused);
            const double vx = std::cos(gamma) * ux, vy = std::cos(gamma) * uy, vz = sgn * std::sin(gamma);
            const P3 q1{q0.x + line * vx, q0.y + line * vy, q0.z + line * vz};
            b.line(q0, q1, psi_u[i]);
            b.varc(q1, psi_u[i], sgn * gamma, -sgn * gamma, o.vertical_radius);
            P3 q2;
            segment_end(b.segs.back(), q2, unused);
            const double miss =
                std::max(std::fabs(q2.x - p1.x), std::max(std::fabs(q2.y - p1.y), std::fabs(q2.z - c.z)));
            if (miss > 1e-6) {
                error = "vertical_radius: depth profile of leg " + std::to_string(i) + " does not close";
                return false;
            }
        }
        const std::size_t j = (i + 1) % n_legs;
        if (joined && std::fabs(theta[j]) > 0.0) b.harc({p1.x, p1.y, c.z}, psi_u[i], theta[j], R);
    }
    lap = b.segs;
    return true;
}

// The validation of the kind's configuration class, in its order; fills the waypoints of a lap.
bool configure(const PathOptions& o, std::vector<P3>& W, bool& closed, std::int64_t& laps, std::string& error) {
    if (!check_positive("radius", o.radius, error) || !check_positive("speed", o.speed, error) ||
        !check_nonnegative("depth", o.depth, error))
        return false;
    const double d = o.depth;
    closed = o.kind != PathKind::comb;
    laps = o.laps == 0 ? (closed ? 2 : 1) : o.laps;
    switch (o.kind) {
        case PathKind::triangle: {
            if (!check_positive("side", o.side, error) || !check_count("laps", laps, error) ||
                !check_waypoints("laps", 3, laps, error))
                return false;
            const double a = o.side;
            W = {{0.0, 0.0, d}, {a, 0.0, d}, {0.5 * a, 0.5 * std::sqrt(3.0) * a, d}};
            return true;
        }
        case PathKind::rectangle:
        case PathKind::path3d: {
            const bool deep = o.kind == PathKind::path3d;
            if (!check_positive("length", o.length, error) || !check_positive("width", o.width, error))
                return false;
            if (deep && (!check_nonnegative("depth_max", o.depth_max, error) ||
                         !check_positive("vertical_radius", o.vertical_radius, error)))
                return false;
            if (!check_count("laps", laps, error) || !check_waypoints("laps", 4, laps, error)) return false;
            const double L = o.length, Wd = o.width, dm = deep ? o.depth_max : d;
            W = {{0.0, 0.0, d}, {L, 0.0, dm}, {L, Wd, dm}, {0.0, Wd, d}};
            return true;
        }
        case PathKind::comb: {
            if (!check_count("legs", o.legs, error) || !check_positive("leg_length", o.leg_length, error) ||
                !check_positive("spacing", o.spacing, error) || !check_count("laps", laps, error))
                return false;
            if (laps != 1) {
                error = "laps: the comb is an open path and runs once; got " + std::to_string(laps);
                return false;
            }
            if (!check_waypoints("legs", 2 * o.legs, 1, error)) return false;
            const double width = static_cast<double>(o.legs - 1) * o.spacing;
            if (width > kMaxExtent) {
                error = "spacing: (legs - 1) x spacing = " + g(width) + " m wide; the limit is " + g(kMaxExtent) +
                        " m (MAX_EXTENT_M)";
                return false;
            }
            W.clear();
            for (std::int64_t i = 0; i < o.legs; ++i) {
                const double y = static_cast<double>(i) * o.spacing;
                const double a = i % 2 == 0 ? 0.0 : o.leg_length, b = i % 2 == 0 ? o.leg_length : 0.0;
                W.push_back({a, y, d});
                W.push_back({b, y, d});
            }
            return true;
        }
    }
    return false;
}

Seg shift_heading(Seg seg, double dpsi) {
    if (dpsi == 0.0) return seg;
    if (seg.kind == LINE) seg.p[6] += dpsi;
    else if (seg.kind == HARC) seg.p[5] += dpsi;
    else seg.p[3] += dpsi;
    return seg;
}

}  // namespace

const char* to_string(PathKind k) {
    switch (k) {
        case PathKind::triangle: return "triangle";
        case PathKind::rectangle: return "rectangle";
        case PathKind::comb: return "comb";
        case PathKind::path3d: return "3d";
    }
    return "?";
}
const char* to_string(Corners c) { return c == Corners::sharp ? "sharp" : "rounded"; }
const char* to_string(CurrentModel m) {
    return m == CurrentModel::paper ? "paper" : m == CurrentModel::constant ? "constant" : "none";
}

bool parse(const std::string& t, PathKind& out) {
    for (PathKind k : {PathKind::triangle, PathKind::rectangle, PathKind::comb, PathKind::path3d})
        if (t == to_string(k)) {
            out = k;
            return true;
        }
    return false;
}
bool parse(const std::string& t, Corners& out) {
    for (Corners c : {Corners::rounded, Corners::sharp})
        if (t == to_string(c)) {
            out = c;
            return true;
        }
    return false;
}
bool parse(const std::string& t, CurrentModel& out) {
    for (CurrentModel m : {CurrentModel::paper, CurrentModel::constant, CurrentModel::none})
        if (t == to_string(m)) {
            out = m;
            return true;
        }
    return false;
}

std::vector<std::string> geometry_keys(PathKind k) {
    switch (k) {
        case PathKind::triangle: return {"side"};
        case PathKind::rectangle: return {"length", "width"};
        case PathKind::comb: return {"legs", "leg_length", "spacing"};
        case PathKind::path3d: return {"length", "width", "depth_max", "vertical_radius"};
    }
    return {};
}

bool Path::build(const PathOptions& o, std::string& error) {
    std::vector<P3> W;
    bool closed = true;
    std::int64_t laps = 1;
    if (!configure(o, W, closed, laps, error)) return false;
    std::vector<Seg> lap;
    double lap_turn = 0.0;
    if (!build_lap(o, W, closed, lap, lap_turn, error)) return false;
    std::vector<Seg> segs;
    std::vector<double> starts;
    double s = 0.0;
    for (std::int64_t k = 0; k < laps; ++k)
        for (const Seg& seg : lap) {
            const Seg sk = shift_heading(seg, static_cast<double>(k) * lap_turn);
            segs.push_back(sk);
            starts.push_back(s);
            s += sk.length;
        }
    if (!std::isfinite(s / o.speed)) {
        error = "speed: " + g(o.speed) + " m/s along " + g(s) + " m takes longer than a float can count";
        return false;
    }
    speed_ = o.speed;
    length_ = s;
    kinds_.clear();
    params_.clear();
    for (const Seg& seg : segs) {
        kinds_.push_back(seg.kind);
        params_.insert(params_.end(), seg.p, seg.p + 7);
    }
    s0_ = starts;
    P3 end;
    double psi;
    segment_end(segs.back(), end, psi);
    end_[0] = end.x;
    end_[1] = end.y;
    end_[2] = end.z;
    end_[3] = psi;
    cached_ = 0;
    return true;
}

void Path::evaluate(double t, double out[18]) const {
    const double s = t * speed_;
    if (s >= length_) {
        for (int c = 0; c < 18; ++c) out[c] = 0.0;
        out[0] = end_[0];
        out[1] = end_[1];
        out[2] = end_[2];
        out[5] = end_[3];
        return;
    }
    std::size_t i = cached_;
    const std::size_t n = s0_.size();
    if (!(s0_[i] <= s && (i + 1 == n || s < s0_[i + 1]))) {
        // the last segment start <= s (bisect_right - 1)
        i = static_cast<std::size_t>(std::upper_bound(s0_.begin(), s0_.end(), s) - s0_.begin()) - 1;
        cached_ = i;
    }
    Seg seg{kinds_[i], 0.0, {}};
    std::copy(&params_[7 * i], &params_[7 * i] + 7, seg.p);
    eval_segment(seg, s - s0_[i], speed_, out);
}

std::vector<std::string> current_keys(CurrentModel m) {
    switch (m) {
        case CurrentModel::paper:
            return {"speed_kn", "speed_amplitude_kn", "speed_frequency", "direction_deg", "direction_amplitude_deg",
                    "direction_frequency"};
        case CurrentModel::constant: return {"speed_kn", "direction_deg"};
        case CurrentModel::none: return {};
    }
    return {};
}

bool Current::build(const CurrentOptions& o, std::string& error) {
    const double deg = kPi / 180.0;  // math.radians multiplies by this constant
    const struct {
        const char* key;
        double value;
    } coefficients[] = {{"speed_kn", o.speed_kn},
                        {"speed_amplitude_kn", o.speed_amplitude_kn},
                        {"speed_frequency", o.speed_frequency},
                        {"direction_deg", o.direction_deg},
                        {"direction_amplitude_deg", o.direction_amplitude_deg},
                        {"direction_frequency", o.direction_frequency}};
    for (const auto& c : coefficients)
        if (!std::isfinite(c.value)) {
            error = std::string(c.key) + ": must be finite, got " + g(c.value);
            return false;
        }
    model_ = o.model;
    v0_ = v1_ = fs_ = b0_ = b1_ = fd_ = 0.0;
    if (o.model == CurrentModel::none) return true;
    if (o.speed_kn < 0.0) {
        error = "speed_kn: must be >= 0, got " + g(o.speed_kn);
        return false;
    }
    double top = o.speed_kn;
    if (o.model == CurrentModel::paper) {
        if (std::fabs(o.speed_amplitude_kn) > o.speed_kn) {
            error = "speed_amplitude_kn: |" + g(o.speed_amplitude_kn) + "| exceeds speed_kn = " + g(o.speed_kn) +
                    ", so the current speed would become negative";
            return false;
        }
        top = o.speed_kn + std::fabs(o.speed_amplitude_kn);
    }
    if (top > kMaxCurrentKn) {
        error = "speed_kn: the current would reach " + g(top) + " kn; the limit is " + g(kMaxCurrentKn) +
                " kn (MAX_SPEED_KN)";
        return false;
    }
    v0_ = o.speed_kn * kKnot;
    b0_ = o.direction_deg * deg;
    if (o.model == CurrentModel::paper) {
        v1_ = o.speed_amplitude_kn * kKnot;
        b1_ = o.direction_amplitude_deg * deg;
        fs_ = o.speed_frequency;
        fd_ = o.direction_frequency;
    }
    return true;
}

void Current::evaluate(double t, double& speed, double& direction) const {
    switch (model_) {
        case CurrentModel::paper:
            speed = v0_ + v1_ * std::sin(fs_ * t);
            direction = b0_ + b1_ * std::sin(fd_ * t);
            return;
        case CurrentModel::constant:
            speed = v0_;
            direction = b0_;
            return;
        case CurrentModel::none:
            speed = 0.0;
            direction = 0.0;
            return;
    }
}

}  // namespace mission
