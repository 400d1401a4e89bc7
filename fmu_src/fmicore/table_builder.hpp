// Building a model's variable table on its layout, the way every model of the project does it.
//
// The layout is one enum per model (its variables.hpp), in table order: a value reference is the
// variable's index in the table. Each enumerator is the first reference of its block; a block of n
// scalars, written FMICORE_BLOCK(name, n), reserves n references and the next block starts where it
// ends, so the numbers follow from the order alone and nothing is numbered by hand. The layout ends
// with n_variables (the table's size) and time = n_variables (FMI 3.0's independent variable).
//
// The table's build() adds every variable with the reference the layout gives it; TableBuilder
// refuses any other order and finish() an incomplete table. The build runs build() (the
// modelDescription.xml tool), so a table that disagrees with its layout fails the build.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "model_info.hpp"

// A block of `size` scalars named `name` .. `name + size - 1` in a layout enum.
#define FMICORE_BLOCK(name, size) name, name##_last_ = name + (size) - 1

namespace fmicore {

class TableBuilder {
public:
    explicit TableBuilder(ModelInfo& info) : info_(info) {}

    /// Appends the variable whose layout reference is vr (which must be the table's next index).
    Variable& add(unsigned vr, const std::string& name, Type type, Causality c, Variability v, Initial i,
                  const std::string& unit, const std::string& description, double start = 0.0) {
        if (vr != info_.variables.size())
            throw std::logic_error("variable table of " + info_.model_identifier + " out of order at " + name +
                                   ": the layout gives it vr " + std::to_string(vr) + ", the table has it at index " +
                                   std::to_string(info_.variables.size()) +
                                   " (add it in build() where its block sits in the layout enum)");
        Variable var;
        var.vr = vr;
        var.name = name;
        var.type = type;
        var.causality = c;
        var.variability = v;
        var.initial = i;
        var.unit = unit;
        var.description = description;
        var.start = start;
        info_.variables.push_back(var);
        return info_.variables.back();
    }
    /// A continuous Float64 input (start 0).
    Variable& input(unsigned vr, const std::string& name, const std::string& unit, const std::string& d) {
        return add(vr, name, Type::Float64, Causality::input, Variability::continuous, Initial::none, unit, d, 0.0);
    }
    /// A continuous Float64 output.
    Variable& output(unsigned vr, const std::string& name, const std::string& unit, const std::string& d) {
        return add(vr, name, Type::Float64, Causality::output, Variability::continuous, Initial::calculated, unit, d);
    }
    /// An output that changes only at communication points (Float64 or Int32).
    Variable& discrete_output(unsigned vr, const std::string& name, Type type, const std::string& unit,
                              const std::string& d) {
        return add(vr, name, type, Causality::output, Variability::discrete, Initial::calculated, unit, d);
    }
    /// Fixed parameters with a start value.
    Variable& param(unsigned vr, const std::string& name, const std::string& unit, const std::string& d, double start) {
        return add(vr, name, Type::Float64, Causality::parameter, Variability::fixed, Initial::exact, unit, d, start);
    }
    Variable& int_param(unsigned vr, const std::string& name, const std::string& d, long start) {
        return add(vr, name, Type::Int32, Causality::parameter, Variability::fixed, Initial::exact, "", d,
                   static_cast<double>(start));
    }
    Variable& bool_param(unsigned vr, const std::string& name, const std::string& d, bool start) {
        return add(vr, name, Type::Boolean, Causality::parameter, Variability::fixed, Initial::exact, "", d,
                   start ? 1.0 : 0.0);
    }
    Variable& string_param(unsigned vr, const std::string& name, const std::string& d, const std::string& start) {
        Variable& v = add(vr, name, Type::String, Causality::parameter, Variability::fixed, Initial::exact, "", d);
        v.start_text = start;
        return v;
    }

    /// Ends the table: it must hold the n_variables of its layout; the independent variable of
    /// FMI 3.0 takes the reference after the last one.
    void finish(unsigned n_variables) {
        if (info_.variables.size() != n_variables)
            throw std::logic_error("variable table of " + info_.model_identifier + " incomplete: " +
                                   std::to_string(info_.variables.size()) + " of the " + std::to_string(n_variables) +
                                   " variables of its layout");
        info_.time_vr = n_variables;
    }

private:
    ModelInfo& info_;
};

/// What every model of the project declares alike: identifier and name, the description, author,
/// MIT licence, the model version (modelDescription.xml's `version`: raised when the same inputs
/// and parameters give other outputs, and only then), the generation tool naming the toolchain
/// release and the model's tool, the core's log categories and a DefaultExperiment of
/// 0 ... 60 s at h = 0.01 s.
inline ModelInfo project_model(const std::string& identifier, const std::string& description,
                               const std::string& model_version, const std::string& release) {
    ModelInfo info;
    std::string folder = identifier;
    for (char& c : folder)
        if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
    info.model_identifier = identifier;
    info.model_name = identifier;
    info.description = description;
    info.author = "auv-cosim contributors";
    info.version = model_version;
    info.generation_tool = "auv-cosim " + release + " (" + folder + "_model_description, from the variable table in fmu_src/" +
                           folder + ")";
    info.license = "MIT";
    info.experiment = {0.0, 60.0, 1e-6, 0.01};
    info.log_categories = {{"logStatusWarning", "warnings"},
                           {"logStatusError", "errors (always logged)"},
                           {"logStatusFatal", "internal failures (always logged)"},
                           {"logCalls", "every FMI call (debug)"}};
    return info;
}

/// A unit by its SI base-unit exponents.
inline Unit si_unit(const char* name, int kg, int m, int s, int rad) {
    Unit u;
    u.name = name;
    u.kg = kg;
    u.m = m;
    u.s = s;
    u.rad = rad;
    return u;
}

/// Gives the unit "rad" among units the display unit deg.
inline void show_rad_in_degrees(std::vector<Unit>& units) {
    for (Unit& u : units)
        if (u.name == "rad") u.display_units.push_back({"deg", 180.0 / 3.141592653589793, 0.0});
}

}  // namespace fmicore
