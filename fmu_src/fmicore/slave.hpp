// The interface a model binding implements for the generic Co-Simulation core (instance.hpp), which
// the FMI 2.0 (fmi2cs/) and FMI 3.0 (fmi3cs/) entry points share. The core owns the state machine,
// time, argument checks, step limits, logging and the exception firewall; a Slave owns the values
// and the dynamics. Every mutating call is all-or-nothing:
// on failure it returns false with a message and leaves the slave exactly as it was.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "model_info.hpp"

namespace fmicore {

class Slave {
public:
    virtual ~Slave() = default;

    /// Stores a value; the caller has checked the index, type, causality, state and finiteness.
    virtual void set_float64(std::size_t index, double value) = 0;
    virtual void set_boolean(std::size_t index, bool value) = 0;
    virtual double get_float64(std::size_t index) const = 0;
    virtual bool get_boolean(std::size_t index) const = 0;
    /// Int32 and String variables (a model without them keeps these; the core never calls them then).
    /// A String is copied; get_string's text stays valid until the variable is set again.
    virtual void set_int32(std::size_t index, std::int32_t value);
    virtual void set_string(std::size_t index, const char* value);
    virtual std::int32_t get_int32(std::size_t index) const;
    virtual const char* get_string(std::size_t index) const;

    /// The experiment's start time, given on entering Initialization Mode (before any output is
    /// read or the parameters are validated); a model whose outputs depend on time keeps it.
    virtual void set_start_time(double /*start_time*/) {}

    /// Initialization Mode: make the outputs those of the initial state with the current
    /// parameters and inputs (called before outputs are read in that mode).
    virtual bool refresh_initial_outputs(std::string& error) = 0;
    /// Validates the parameters and sets up the initial state.
    virtual bool exit_initialization(std::string& error) = 0;
    /// The largest internal sub-step [s] of the fixed-step integrator (after initialization); the
    /// core checks it against the limits of limits.hpp and derives the sub-step count from it.
    virtual double max_substep() const = 0;
    /// Advances from t_c to t_c + h in n equal sub-steps (already checked: h within the limits,
    /// t_c matches, 1 <= n <= kMaxSubsteps); all or nothing.
    virtual bool do_step(double t_c, double h, long n, std::string& error) = 0;
    /// Back to the start values (the state after instantiation).
    virtual void reset() = 0;

    /// Serialized state: state_size() bytes now (a model with a growing state, such as a rule base,
    /// gives its current size), written by save_state.
    virtual std::size_t state_size() const = 0;
    virtual void save_state(unsigned char* out) const = 0;
    /// Restores a state of size bytes saved by save_state (of this or another instance); initialized
    /// says whether the slave will be past Initialization Mode (derived data must then be rebuilt).
    /// Checks the size itself. All or nothing.
    virtual bool load_state(const unsigned char* in, std::size_t size, bool initialized, std::string& error) = 0;
};

/// Provided by the binding: the variable table (also what the build-time tools write the model
/// description from) and a factory.
const ModelInfo& model_info();
std::unique_ptr<Slave> create_slave();

}  // namespace fmicore
