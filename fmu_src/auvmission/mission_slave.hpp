// The binding between the generic Co-Simulation core (both FMI versions) and the mission core:
// parameters to the path and the current, their outputs at each communication point.
#pragma once

#include <string>

#include "../fmicore/table_slave.hpp"
#include "../mission/mission.hpp"
#include "variables.hpp"

namespace auvmission {

/// Builds the path and the current from the parameters of a table part (error names the parameter).
bool mission_of(const std::vector<double>& values, const std::vector<std::string>& texts, mission::Path& path,
                mission::Current& current, std::string& error);

class MissionSlave final : public fmicore::TableSlave {
public:
    MissionSlave();

    void set_start_time(double start_time) override { start_time_ = start_time; }
    bool refresh_initial_outputs(std::string& error) override;
    bool exit_initialization(std::string& error) override;
    double max_substep() const override;
    bool do_step(double t_c, double h, long n, std::string& error) override;
    void reset() override;

protected:
    std::size_t extra_size() const override;
    void save_extra(unsigned char* out) const override;
    bool load_extra(const std::vector<double>& values, const std::vector<std::string>& texts, const unsigned char* in,
                    std::size_t size, bool initialized, std::string& error) override;

private:
    /// The outputs at time t (t >= 0).
    void publish(double t);

    mission::Path path_;
    mission::Current current_;
    /// Time keeping: the steps so far lie on the grid origin + k h_grid (the master's t_k = t0 + k h)
    /// while on_grid; the outputs then come at origin + (k + 1) h_grid, else at t_c + h.
    struct Clock {
        double start_time;
        double origin;
        double h_grid;
        double k;  // steps on the grid (an integer below 2^53)
        std::uint32_t stepped;
        std::uint32_t on_grid;
    };
    double start_time_ = 0.0;
    Clock clock_{};
};

}  // namespace auvmission
