// The binding between the generic Co-Simulation core (both FMI versions) and the controller core:
// parameters to ctrl::Options, one controller step per communication step (sampled at its start,
// tau held over it), the outputs, and the FMU state (the variables, then the rule base).
#pragma once

#include <memory>
#include <string>

#include "../controller/fnn_controller.hpp"
#include "../fmicore/table_slave.hpp"
#include "variables.hpp"

namespace auvcontroller {

/// The options the parameters of a table part give, checked (error names the parameter).
bool options_of(const std::vector<double>& values, const std::vector<std::string>& texts, ctrl::Options& o,
                std::string& error);

class ControllerSlave final : public fmicore::TableSlave {
public:
    ControllerSlave();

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
    void publish();
    std::unique_ptr<ctrl::Controller> ctrl_;  // after initialization
};

}  // namespace auvcontroller
