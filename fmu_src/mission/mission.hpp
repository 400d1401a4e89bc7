// The mission of a scenario as a pure C++ core (no FMI types): the reference path eta_d, eta_d_dot,
// eta_d_ddot of cosim.trajectories and the ocean current of cosim.current, with the same geometry,
// validation and expressions (cosim/TRAJECTORIES.md states the shapes). README.md of this folder
// says where the C++ and the Python may differ in the last bits and why.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mission {

enum class PathKind : std::uint32_t { triangle = 0, rectangle = 1, comb = 2, path3d = 3 };
enum class Corners : std::uint32_t { rounded = 0, sharp = 1 };
enum class CurrentModel : std::uint32_t { paper = 0, constant = 1, none = 2 };

/// One knot [m/s]; the paper's speed along the path, 4 kn [m/s].
constexpr double kKnot = 1852.0 / 3600.0;
constexpr double kPaperSpeed = 4.0 * kKnot;
/// cosim.trajectories.MAX_EXTENT_M, MAX_WAYPOINTS; cosim.current.MAX_SPEED_KN.
constexpr double kMaxExtent = 1e7;
constexpr std::int64_t kMaxWaypoints = 20000;
constexpr double kMaxCurrentKn = 25.0;

const char* to_string(PathKind k);
const char* to_string(Corners c);
const char* to_string(CurrentModel m);
bool parse(const std::string& text, PathKind& out);
bool parse(const std::string& text, Corners& out);
bool parse(const std::string& text, CurrentModel& out);

/// A scenario's [trajectory] table (and the path depth); the defaults are cosim.trajectories'.
/// laps = 0 means the kind's default (2 for the closed paths, 1 for the comb).
struct PathOptions {
    PathKind kind = PathKind::triangle;
    Corners corners = Corners::rounded;
    double radius = 50.0;
    double speed = kPaperSpeed;
    std::int64_t laps = 0;
    double depth = 10.0;
    // geometry (each kind reads its own keys)
    double side = 600.0;
    double length = 800.0;
    double width = 400.0;
    std::int64_t legs = 5;
    double leg_length = 500.0;
    double spacing = 100.0;
    double depth_max = 50.0;
    double vertical_radius = 200.0;
};

/// The geometry keys a kind reads ("side" for the triangle, ...).
std::vector<std::string> geometry_keys(PathKind k);

/// A reference path: segments (lines, horizontal and vertical arcs) flown at constant speed.
class Path {
public:
    /// Builds the path; on failure returns false with error naming the key as cosim.trajectories
    /// does ("radius: 300 m is too large: ...").
    bool build(const PathOptions& o, std::string& error);

    /// eta_d, eta_d_dot, eta_d_ddot at time t >= 0 (rows of out, 3 x 6). After the end the end
    /// pose is held with zero derivatives.
    void evaluate(double t, double out[18]) const;

    double length() const { return length_; }
    double duration() const { return length_ / speed_; }
    std::size_t n_segments() const { return kinds_.size(); }

private:
    double speed_ = kPaperSpeed;
    double length_ = 0.0;
    std::vector<int> kinds_;
    std::vector<double> s0_;      // start arc length of each segment
    std::vector<double> params_;  // 7 per segment (cosim.trajectories' parameter rows)
    double end_[4] = {0, 0, 0, 0};
    mutable std::size_t cached_ = 0;
};

/// A scenario's [current] table; the defaults are cosim.current's.
struct CurrentOptions {
    CurrentModel model = CurrentModel::paper;
    double speed_kn = 0.5;
    double speed_amplitude_kn = 0.1;
    double speed_frequency = 0.01;
    double direction_deg = 50.0;
    double direction_amplitude_deg = 10.0;
    double direction_frequency = 0.01;
};

/// The coefficients a model reads ("speed_kn", ...).
std::vector<std::string> current_keys(CurrentModel m);

class Current {
public:
    bool build(const CurrentOptions& o, std::string& error);
    /// Speed [m/s] and direction the water flows towards, clockwise from north [rad], at time t.
    void evaluate(double t, double& speed, double& direction) const;

private:
    CurrentModel model_ = CurrentModel::paper;
    double v0_ = 0.0, v1_ = 0.0, fs_ = 0.0, b0_ = 0.0, b1_ = 0.0, fd_ = 0.0;
};

}  // namespace mission
