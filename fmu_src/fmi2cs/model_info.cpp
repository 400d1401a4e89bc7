#include "model_info.hpp"

#include <cstdio>

namespace fmi2cs {

const char* to_string(Type t) {
    switch (t) {
        case Type::Real: return "Real";
        case Type::Boolean: return "Boolean";
    }
    return "?";
}

const char* to_string(Causality c) {
    switch (c) {
        case Causality::parameter: return "parameter";
        case Causality::input: return "input";
        case Causality::output: return "output";
    }
    return "?";
}

const char* to_string(Variability v) {
    switch (v) {
        case Variability::fixed: return "fixed";
        case Variability::tunable: return "tunable";
        case Variability::continuous: return "continuous";
    }
    return "?";
}

const char* to_string(Initial i) {
    switch (i) {
        case Initial::none: return "";
        case Initial::exact: return "exact";
        case Initial::calculated: return "calculated";
    }
    return "?";
}

unsigned long long fnv1a64(const void* data, std::size_t size, unsigned long long basis) {
    const auto* p = static_cast<const unsigned char*>(data);
    unsigned long long h = basis;
    for (std::size_t i = 0; i < size; ++i) {
        h ^= p[i];
        h *= 1099511628211ULL;
    }
    return h;
}

std::string interface_guid(const ModelInfo& info) {
    std::string key = info.model_identifier + "\n2.0\n";
    for (const Variable& v : info.variables) {
        key += std::to_string(v.vr);
        key += '\x1f';
        key += v.name;
        key += '\x1f';
        key += to_string(v.type);
        key += '\x1f';
        key += to_string(v.causality);
        key += '\x1f';
        key += to_string(v.variability);
        key += '\x1f';
        key += v.unit;
        key += '\n';
    }
    const unsigned long long h1 = fnv1a64(key.data(), key.size());
    const unsigned long long h2 = fnv1a64(key.data(), key.size(), h1 ^ 0x9e3779b97f4a7c15ULL);
    unsigned char b[16];
    for (int i = 0; i < 8; ++i) {
        b[i] = static_cast<unsigned char>(h1 >> (56 - 8 * i));
        b[8 + i] = static_cast<unsigned char>(h2 >> (56 - 8 * i));
    }
    b[6] = static_cast<unsigned char>((b[6] & 0x0f) | 0x80);  // RFC 9562 version 8 (custom)
    b[8] = static_cast<unsigned char>((b[8] & 0x3f) | 0x80);  // RFC variant
    char out[40];
    std::snprintf(out, sizeof out,
                  "{%02x%02x%02x%02x-%02x%02x-%02x%02x-%02x%02x-%02x%02x%02x%02x%02x%02x}", b[0], b[1],
                  b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], b[11], b[12], b[13], b[14],
                  b[15]);
    return out;
}

namespace {

std::string esc(const std::string& s) {
    std::string o;
    for (char c : s) {
        switch (c) {
            case '&': o += "&amp;"; break;
            case '<': o += "&lt;"; break;
            case '>': o += "&gt;"; break;
            case '"': o += "&quot;"; break;
            case '\'': o += "&apos;"; break;
            default: o += c;
        }
    }
    return o;
}

std::string num(double x) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", x);
    // shortest form that round-trips
    for (int prec = 1; prec <= 17; ++prec) {
        char b2[40];
        std::snprintf(b2, sizeof b2, "%.*g", prec, x);
        double back = 0.0;
        std::sscanf(b2, "%lf", &back);
        if (back == x) return b2;
    }
    return buf;
}

const char* boolstr(bool b) { return b ? "true" : "false"; }

}  // namespace

std::string model_description_xml(const ModelInfo& info) {
    std::string x;
    x += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
    x += "<fmiModelDescription\n  fmiVersion=\"2.0\"\n  modelName=\"" + esc(info.model_name) + "\"\n";
    x += "  guid=\"" + interface_guid(info) + "\"\n";
    x += "  description=\"" + esc(info.description) + "\"\n";
    x += "  author=\"" + esc(info.author) + "\"\n";
    x += "  version=\"" + esc(info.version) + "\"\n";
    if (!info.license.empty()) x += "  license=\"" + esc(info.license) + "\"\n";
    x += "  generationTool=\"" + esc(info.generation_tool) + "\"\n";
    x += "  variableNamingConvention=\"structured\"\n  numberOfEventIndicators=\"0\">\n";
    x += "  <CoSimulation\n    modelIdentifier=\"" + esc(info.model_identifier) + "\"\n";
    x += std::string("    canHandleVariableCommunicationStepSize=\"") +
         boolstr(info.can_handle_variable_step) + "\"\n";
    x += std::string("    canGetAndSetFMUstate=\"") + boolstr(info.can_get_and_set_state) + "\"\n";
    x += std::string("    canSerializeFMUstate=\"") + boolstr(info.can_serialize_state) + "\"\n";
    x += "    canNotUseMemoryManagementFunctions=\"true\"\n";
    x += "    canInterpolateInputs=\"false\"\n    maxOutputDerivativeOrder=\"0\"\n";
    x += "    canRunAsynchronuously=\"false\"\n    canBeInstantiatedOnlyOncePerProcess=\"false\"\n";
    x += "    providesDirectionalDerivative=\"false\"";
    if (info.source_files.empty()) {
        x += "/>\n";
    } else {
        x += ">\n    <SourceFiles>\n";
        for (const std::string& f : info.source_files) x += "      <File name=\"" + esc(f) + "\"/>\n";
        x += "    </SourceFiles>\n  </CoSimulation>\n";
    }

    x += "  <UnitDefinitions>\n";
    for (const Unit& u : info.units) {
        x += "    <Unit name=\"" + esc(u.name) + "\">\n      <BaseUnit";
        const std::pair<const char*, int> exps[] = {{"kg", u.kg}, {"m", u.m},     {"s", u.s},
                                                    {"A", u.A},   {"K", u.K},     {"mol", u.mol},
                                                    {"cd", u.cd}, {"rad", u.rad}};
        for (const auto& e : exps)
            if (e.second != 0) x += std::string(" ") + e.first + "=\"" + std::to_string(e.second) + "\"";
        x += "/>\n";
        for (const DisplayUnit& d : u.display_units) {
            x += "      <DisplayUnit name=\"" + esc(d.name) + "\" factor=\"" + num(d.factor) + "\"";
            if (d.offset != 0.0) x += " offset=\"" + num(d.offset) + "\"";
            x += "/>\n";
        }
        x += "    </Unit>\n";
    }
    x += "  </UnitDefinitions>\n";

    x += "  <LogCategories>\n";
    for (const LogCategory& c : info.log_categories)
        x += "    <Category name=\"" + esc(c.name) + "\" description=\"" + esc(c.description) + "\"/>\n";
    x += "  </LogCategories>\n";

    const DefaultExperiment& e = info.experiment;
    x += "  <DefaultExperiment startTime=\"" + num(e.start_time) + "\" stopTime=\"" + num(e.stop_time) +
         "\" tolerance=\"" + num(e.tolerance) + "\" stepSize=\"" + num(e.step_size) + "\"/>\n";

    x += "  <ModelVariables>\n";
    std::size_t index = 0;
    for (const Variable& v : info.variables) {
        ++index;
        x += "    <!-- index " + std::to_string(index) + " -->\n";
        x += "    <ScalarVariable name=\"" + esc(v.name) + "\" valueReference=\"" + std::to_string(v.vr) +
             "\" description=\"" + esc(v.description) + "\" causality=\"" + to_string(v.causality) +
             "\" variability=\"" + to_string(v.variability) + "\"";
        if (v.initial != Initial::none) x += std::string(" initial=\"") + to_string(v.initial) + "\"";
        x += ">\n      <";
        x += to_string(v.type);
        if (v.type == Type::Real) {
            if (!v.unit.empty()) x += " unit=\"" + esc(v.unit) + "\"";
            if (!v.display_unit.empty()) x += " displayUnit=\"" + esc(v.display_unit) + "\"";
            if (v.has_start()) x += " start=\"" + num(v.start) + "\"";
        } else if (v.has_start()) {
            x += std::string(" start=\"") + (v.start != 0.0 ? "true" : "false") + "\"";
        }
        x += "/>\n    </ScalarVariable>\n";
    }
    x += "  </ModelVariables>\n";

    x += "  <ModelStructure>\n    <Outputs>\n";
    index = 0;
    for (const Variable& v : info.variables) {
        ++index;
        if (v.causality == Causality::output)
            x += "      <Unknown index=\"" + std::to_string(index) + "\" dependencies=\"\"/>\n";
    }
    x += "    </Outputs>\n    <InitialUnknowns>\n";
    index = 0;
    for (const Variable& v : info.variables) {
        ++index;
        if (v.causality != Causality::output || v.initial != Initial::calculated) continue;
        x += "      <Unknown index=\"" + std::to_string(index) + "\"";
        if (!v.depends_on_all) {
            x += " dependencies=\"";
            for (std::size_t k = 0; k < v.initial_dependencies.size(); ++k) {
                if (k) x += ' ';
                x += std::to_string(v.initial_dependencies[k] + 1);
            }
            x += "\"";
        }
        x += "/>\n";
    }
    x += "    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n";
    return x;
}

}  // namespace fmi2cs
