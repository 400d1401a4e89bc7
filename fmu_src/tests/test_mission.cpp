// Native tests of the mission core (no FMI): the path lengths of cosim/TRAJECTORIES.md, a
// continuous reference with rounded corners, the end pose held, the currents, and refusals that
// name the key. The 1e-12 agreement with cosim.trajectories / cosim.current is tests/fmu/.
#include <cmath>
#include <cstdio>
#include <string>

#include "../mission/mission.hpp"

namespace {

int failures = 0;

void check(bool ok, const std::string& what) {
    if (!ok) {
        std::printf("FAIL: %s\n", what.c_str());
        ++failures;
    }
}

mission::Path built(const mission::PathOptions& o) {
    mission::Path p;
    std::string e;
    check(p.build(o, e), "build: " + e);
    return p;
}

void test_lengths() {
    // cosim/TRAJECTORIES.md, "Lengths and durations at the defaults"
    const struct {
        mission::PathKind kind;
        mission::Corners corners;
        double total;
        double duration;
    } rows[] = {{mission::PathKind::triangle, mission::Corners::sharp, 3600.000, 1749.46},
                {mission::PathKind::triangle, mission::Corners::rounded, 3189.088, 1549.77},
                {mission::PathKind::rectangle, mission::Corners::sharp, 4800.000, 2332.61},
                {mission::PathKind::rectangle, mission::Corners::rounded, 4628.319, 2249.18},
                {mission::PathKind::comb, mission::Corners::sharp, 2900.000, 1409.29},
                {mission::PathKind::comb, mission::Corners::rounded, 2728.319, 1325.86},
                {mission::PathKind::path3d, mission::Corners::sharp, 4803.998, 2334.56},
                {mission::PathKind::path3d, mission::Corners::rounded, 4632.937, 2251.43}};
    for (const auto& r : rows) {
        mission::PathOptions o;
        o.kind = r.kind;
        o.corners = r.corners;
        const mission::Path p = built(o);
        const std::string name = std::string(mission::to_string(r.kind)) + " " + mission::to_string(r.corners);
        check(std::fabs(p.length() - r.total) < 1e-3, name + " length " + std::to_string(p.length()));
        check(std::fabs(p.duration() - r.duration) < 0.01, name + " duration " + std::to_string(p.duration()));
    }
}

void test_continuity_and_end() {
    for (mission::PathKind kind :
         {mission::PathKind::triangle, mission::PathKind::rectangle, mission::PathKind::comb, mission::PathKind::path3d}) {
        mission::PathOptions o;
        o.kind = kind;
        const mission::Path p = built(o);
        double prev[18];
        p.evaluate(0.0, prev);
        double worst_pos = 0.0, worst_vel = 0.0;
        for (double t = 0.005; t < p.duration(); t += 0.005) {
            double cur[18];
            p.evaluate(t, cur);
            for (int i = 0; i < 3; ++i) {
                worst_pos = std::fmax(worst_pos, std::fabs(cur[i] - prev[i]));
                worst_vel = std::fmax(worst_vel, std::fabs(cur[6 + i] - prev[6 + i]));
            }
            for (int i = 0; i < 18; ++i) prev[i] = cur[i];
        }
        const std::string name = mission::to_string(kind);
        // 0.005 s at 2.06 m/s: at most 0.0103 m per sample; the velocity turns by at most U^2/R dt
        check(worst_pos < 0.0104, name + ": eta_d is continuous (" + std::to_string(worst_pos) + " m per 5 ms)");
        check(worst_vel < 1e-3, name + ": eta_d_dot is continuous with rounded corners (" +
                                    std::to_string(worst_vel) + " m/s per 5 ms)");
        double end[18];
        p.evaluate(p.duration() + 100.0, end);
        check(end[6] == 0.0 && end[7] == 0.0 && end[12] == 0.0, name + ": the end pose is held at rest");
    }
}

void test_currents() {
    mission::Current c;
    std::string e;
    check(c.build(mission::CurrentOptions(), e), "paper current: " + e);
    double v = 0, b = 0;
    c.evaluate(0.0, v, b);
    check(std::fabs(v - 0.5 * mission::kKnot) < 1e-15 && std::fabs(b - 50.0 * 3.141592653589793 / 180.0) < 1e-15,
          "paper current at t = 0: 0.5 kn towards 50 deg");
    mission::CurrentOptions none;
    none.model = mission::CurrentModel::none;
    check(c.build(none, e), "no current");
    c.evaluate(123.0, v, b);
    check(v == 0.0 && b == 0.0, "no current is 0, 0");
    mission::CurrentOptions bad;
    bad.speed_amplitude_kn = 0.6;
    check(!c.build(bad, e) && e.rfind("speed_amplitude_kn:", 0) == 0, "an amplitude above the mean named: " + e);
    bad = mission::CurrentOptions();
    bad.model = mission::CurrentModel::constant;
    bad.speed_kn = 30.0;
    check(!c.build(bad, e) && e.rfind("speed_kn:", 0) == 0, "a current above 25 kn named: " + e);
}

void test_refusals() {
    std::string e;
    mission::Path p;
    mission::PathOptions o;
    o.radius = 400.0;
    check(!p.build(o, e) && e.rfind("radius:", 0) == 0, "a radius too large for the legs named: " + e);
    o = mission::PathOptions();
    o.kind = mission::PathKind::comb;
    o.laps = 2;
    check(!p.build(o, e) && e.rfind("laps:", 0) == 0, "a comb of 2 laps named: " + e);
    o = mission::PathOptions();
    o.side = -1.0;
    check(!p.build(o, e) && e.rfind("side:", 0) == 0, "a negative side named: " + e);
    o = mission::PathOptions();
    o.kind = mission::PathKind::path3d;
    o.vertical_radius = 1e6;
    check(!p.build(o, e) && e.rfind("vertical_radius:", 0) == 0, "a vertical radius too large named: " + e);
    o = mission::PathOptions();
    o.laps = 7000;
    check(!p.build(o, e) && e.rfind("laps:", 0) == 0, "more than 20000 waypoints named: " + e);
}

}  // namespace

int main() {
    test_lengths();
    test_continuity_and_end();
    test_currents();
    test_refusals();
    if (failures) {
        std::printf("%d check(s) failed\n", failures);
        return 1;
    }
    std::printf("mission core: all checks passed\n");
    return 0;
}
