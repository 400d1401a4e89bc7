// The one binding between the generic Co-Simulation core (both FMI versions) and the AUV model.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <type_traits>

#include "../fmicore/slave.hpp"
#include "../model/auv_model.hpp"
#include "variables.hpp"

namespace auv6dof {

/// Everything an FMU state holds besides the core's time and machine state:
/// every Real variable by value reference (inputs, outputs with the continuous state, parameters),
/// the attitude quaternion and munk. Trivially copyable: get/set/serialize are copies.
struct PlantState {
    double real[vr::n_real];
    double q[4];         // attitude quaternion [eta, eps1, eps2, eps3], {b} -> {n}
    std::uint32_t munk;  // 0 or 1
    std::uint32_t reserved;
};
static_assert(std::is_trivially_copyable<PlantState>::value, "FMU state must be trivially copyable");

/// The start values of the variable table.
PlantState start_state();

/// Parameters from the state's values (no checks).
auv::Parameters parameters_of(const PlantState& s);

/// Checks the parameters as ExitInitializationMode does; on failure names the parameter.
bool validate(const PlantState& s, std::string& error);

class PlantSlave final : public fmicore::Slave {
public:
    PlantSlave();

    void set_float64(std::size_t index, double value) override;
    void set_boolean(std::size_t index, bool value) override;
    double get_float64(std::size_t index) const override;
    bool get_boolean(std::size_t index) const override;
    bool refresh_initial_outputs(std::string& error) override;
    bool exit_initialization(std::string& error) override;
    double max_substep() const override { return s_.real[vr::h_max]; }
    bool do_step(double t_c, double h, long n, std::string& error) override;
    void reset() override;
    std::size_t state_size() const override { return sizeof(PlantState); }
    void save_state(unsigned char* out) const override;
    bool load_state(const unsigned char* in, std::size_t size, bool initialized, std::string& error) override;

private:
    PlantState s_;
    std::optional<auv::Vehicle> vehicle_;  // derived from s_'s parameters after initialization
};

}  // namespace auv6dof
