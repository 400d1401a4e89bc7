#include "mission_slave.hpp"

#include <cmath>
#include <cstring>

#include "../fmicore/format.hpp"
#include "../fmicore/limits.hpp"

namespace auvmission {
namespace {

const std::string kInvalid = "invalid parameter: ";

const fmicore::Variable& var(unsigned ref) { return table().variables[ref]; }

bool at_start(const std::vector<double>& values, const std::vector<std::string>& texts, unsigned ref) {
    return fmicore::TableSlave::is_start(table(), values, texts, ref);
}

std::string join(const std::vector<std::string>& keys) {
    std::string s;
    for (const std::string& k : keys) s += (s.empty() ? "" : ", ") + k;
    return s.empty() ? "none" : s;
}

// "radius: must be ..." from the core (cosim.trajectories' message) -> the parameter's FMI name
std::string with_fmi_name(const std::string& message, const char* table_prefix) {
    const std::size_t colon = message.find(':');
    if (colon == std::string::npos) return kInvalid + message;
    const std::string key = message.substr(0, colon);
    for (const fmicore::Variable& v : table().variables) {
        const std::string& n = v.name;
        if (n.size() > key.size() && n.compare(n.size() - key.size(), key.size(), key) == 0 &&
            n[n.size() - key.size() - 1] == '.' && n.compare(0, std::strlen(table_prefix), table_prefix) == 0)
            return kInvalid + n + message.substr(colon);
    }
    return kInvalid + table_prefix + " " + message;
}

}  // namespace

bool mission_of(const std::vector<double>& values, const std::vector<std::string>& texts, mission::Path& path,
                mission::Current& current, std::string& error) {
    mission::PathOptions p;
    if (!mission::parse(texts[vr::kind], p.kind)) {
        error = kInvalid + "trajectory.kind = '" + texts[vr::kind] + "' is not one of triangle, rectangle, comb, 3d";
        return false;
    }
    if (!mission::parse(texts[vr::corners], p.corners)) {
        error = kInvalid + "trajectory.corners = '" + texts[vr::corners] + "' is not one of rounded, sharp";
        return false;
    }
    p.radius = values[vr::radius];
    p.speed = values[vr::speed];
    p.laps = static_cast<std::int64_t>(values[vr::laps]);
    p.depth = values[vr::depth];
    p.side = values[vr::side];
    p.length = values[vr::length];
    p.width = values[vr::width];
    p.legs = static_cast<std::int64_t>(values[vr::legs]);
    p.leg_length = values[vr::leg_length];
    p.spacing = values[vr::spacing];
    p.depth_max = values[vr::depth_max];
    p.vertical_radius = values[vr::vertical_radius];
    if (p.laps < 0) {
        error = kInvalid + "trajectory.laps = " + std::to_string(p.laps) + " must be >= 1 (or 0: the kind's default)";
        return false;
    }
    // a geometry key the kind does not read, set to another value, is a mistake (as in a scenario file)
    const std::vector<std::string> keys = mission::geometry_keys(p.kind);
    for (unsigned k = vr::side; k <= vr::vertical_radius; ++k) {
        const std::string key = var(k).name.substr(std::strlen("trajectory.geometry."));
        bool used = false;
        for (const std::string& name : keys) used = used || name == key;
        if (!used && !at_start(values, texts, k)) {
            error = kInvalid + var(k).name + " is set, but a " + mission::to_string(p.kind) +
                    " path has the geometry keys " + join(keys);
            return false;
        }
    }
    mission::CurrentOptions c;
    if (!mission::parse(texts[vr::model], c.model)) {
        error = kInvalid + "current.model = '" + texts[vr::model] + "' is not one of paper, constant, none";
        return false;
    }
    c.speed_kn = values[vr::speed_kn];
    c.speed_amplitude_kn = values[vr::speed_amplitude_kn];
    c.speed_frequency = values[vr::speed_frequency];
    c.direction_deg = values[vr::direction_deg];
    c.direction_amplitude_deg = values[vr::direction_amplitude_deg];
    c.direction_frequency = values[vr::direction_frequency];
    const std::vector<std::string> ckeys = mission::current_keys(c.model);
    for (unsigned k = vr::speed_kn; k <= vr::direction_frequency; ++k) {
        const std::string key = var(k).name.substr(std::strlen("current."));
        bool used = false;
        for (const std::string& name : ckeys) used = used || name == key;
        if (!used && !at_start(values, texts, k)) {
            error = kInvalid + var(k).name + " is set, but the " + mission::to_string(c.model) +
                    " current has the coefficients " + join(ckeys);
            return false;
        }
    }
    std::string e;
    if (!path.build(p, e)) {
        error = with_fmi_name(e, "trajectory");
        return false;
    }
    if (!current.build(c, e)) {
        error = with_fmi_name(e, "current");
        return false;
    }
    return true;
}

MissionSlave::MissionSlave() : fmicore::TableSlave(table()) {}

void MissionSlave::publish(double t) {
    double ref[18];
    path_.evaluate(t, ref);
    for (int i = 0; i < 6; ++i) {
        values_[vr::eta_d + i] = ref[i];
        values_[vr::eta_d_dot + i] = ref[6 + i];
        values_[vr::eta_d_ddot + i] = ref[12 + i];
    }
    current_.evaluate(t, values_[vr::current_speed], values_[vr::current_direction]);
}

bool MissionSlave::refresh_initial_outputs(std::string& error) {
    if (!(start_time_ >= 0.0)) {
        error = "startTime = " + fmicore::shortest(start_time_) + " s: the path starts at t = 0 s, so the experiment "
                "must start at t >= 0";
        return false;
    }
    mission::Path path;
    mission::Current current;
    if (!mission_of(values_, texts_, path, current, error)) return false;
    path_ = path;
    current_ = current;
    publish(start_time_);
    return true;
}

bool MissionSlave::exit_initialization(std::string& error) {
    if (!refresh_initial_outputs(error)) return false;
    clock_ = Clock{start_time_, start_time_, 0.0, 0.0, 0u, 1u};
    return true;
}

double MissionSlave::max_substep() const { return fmicore::kMaxSubstep; }

bool MissionSlave::do_step(double t_c, double h, long /*n*/, std::string& /*error*/) {
    Clock c = clock_;
    if (!c.stepped) {
        c.origin = t_c;
        c.h_grid = h;
        c.stepped = 1u;
    }
    c.on_grid = c.on_grid && h == c.h_grid && t_c == c.origin + c.k * c.h_grid ? 1u : 0u;
    double t_end;
    if (c.on_grid) {
        c.k += 1.0;
        t_end = c.origin + c.k * c.h_grid;
    } else {
        t_end = t_c + h;
    }
    publish(t_end);
    clock_ = c;
    return true;
}

void MissionSlave::reset() {
    reset_values();
    path_ = mission::Path();
    current_ = mission::Current();
    start_time_ = 0.0;
    clock_ = Clock{};
}

std::size_t MissionSlave::extra_size() const { return sizeof(Clock); }

void MissionSlave::save_extra(unsigned char* out) const {
    Clock c = clock_;
    c.start_time = start_time_;
    std::memcpy(out, &c, sizeof c);
}

bool MissionSlave::load_extra(const std::vector<double>& values, const std::vector<std::string>& texts,
                              const unsigned char* in, std::size_t size, bool initialized, std::string& error) {
    if (size != sizeof(Clock)) {
        error = "the mission part of the state has " + std::to_string(size) + " bytes, expected " +
                std::to_string(sizeof(Clock));
        return false;
    }
    Clock c;
    std::memcpy(&c, in, sizeof c);
    if (!std::isfinite(c.start_time) || !std::isfinite(c.origin) || !std::isfinite(c.h_grid) ||
        !(c.k >= 0.0 && c.k == std::floor(c.k)) || c.stepped > 1u || c.on_grid > 1u) {
        error = "the mission part of the state is invalid";
        return false;
    }
    mission::Path path;
    mission::Current current;
    if (initialized) {
        if (!(c.start_time >= 0.0)) {
            error = "the mission state starts before t = 0";
            return false;
        }
        if (!mission_of(values, texts, path, current, error)) return false;
    }
    path_ = path;
    current_ = current;
    start_time_ = c.start_time;
    clock_ = c;
    return true;
}

}  // namespace auvmission

namespace fmicore {

std::unique_ptr<Slave> create_slave() { return std::make_unique<auvmission::MissionSlave>(); }

}  // namespace fmicore
