// Building a variable table in order: each added variable takes the next value reference (its
// index in the table), so no binding numbers its variables by hand; the binding keeps the
// references the builder returns. The independent variable of FMI 3.0 takes the reference after
// the last variable (finish()).
#pragma once

#include <string>
#include <vector>

#include "model_info.hpp"

namespace fmicore {

class TableBuilder {
public:
    explicit TableBuilder(ModelInfo& info) : info_(info) {}

    /// Appends a variable; returns its value reference.
    unsigned add(const std::string& name, Type type, Causality c, Variability v, Initial i, const std::string& unit,
                 const std::string& description, double start = 0.0) {
        Variable var;
        var.vr = static_cast<unsigned>(info_.variables.size());
        var.name = name;
        var.type = type;
        var.causality = c;
        var.variability = v;
        var.initial = i;
        var.unit = unit;
        var.description = description;
        var.start = start;
        info_.variables.push_back(var);
        return var.vr;
    }
    unsigned input(const std::string& name, const std::string& unit, const std::string& d) {
        return add(name, Type::Float64, Causality::input, Variability::continuous, Initial::none, unit, d);
    }
    /// An output; discrete = piecewise constant between communication points.
    unsigned output(const std::string& name, Type type, Variability v, const std::string& unit, const std::string& d) {
        return add(name, type, Causality::output, v, Initial::calculated, unit, d);
    }
    unsigned param(const std::string& name, const std::string& unit, const std::string& d, double start) {
        return add(name, Type::Float64, Causality::parameter, Variability::fixed, Initial::exact, unit, d, start);
    }
    unsigned int_param(const std::string& name, const std::string& d, long start) {
        return add(name, Type::Int32, Causality::parameter, Variability::fixed, Initial::exact, "", d,
                   static_cast<double>(start));
    }
    unsigned string_param(const std::string& name, const std::string& d, const std::string& start) {
        const unsigned vr = add(name, Type::String, Causality::parameter, Variability::fixed, Initial::exact, "", d);
        info_.variables.back().start_text = start;
        return vr;
    }
    Variable& last() { return info_.variables.back(); }
    /// The independent variable's reference: the one after the last variable.
    void finish() { info_.time_vr = static_cast<unsigned>(info_.variables.size()); }

private:
    ModelInfo& info_;
};

/// What every model of the project declares alike: identifier and name, author, MIT licence, the
/// version, "<identifier in lower case>_model_description" as the generation tool, the core's log
/// categories and a DefaultExperiment of 0 ... 60 s at h = 0.01 s.
inline ModelInfo project_model(const std::string& identifier, const std::string& description,
                               const std::string& version) {
    ModelInfo info;
    std::string folder = identifier;
    for (char& c : folder)
        if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
    info.model_identifier = identifier;
    info.model_name = identifier;
    info.description = description;
    info.author = "auv-cosim contributors";
    info.version = version;
    info.generation_tool = folder + "_model_description (from the variable table in fmu_src/" + folder + ")";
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
