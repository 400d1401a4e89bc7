#include "model_info.hpp"

#include <cstdio>
#include <utility>

#include "format.hpp"

namespace fmicore {

const char* type_name(Type t, FmiVersion version) {
    switch (t) {
        case Type::Float64: return version == FmiVersion::v2 ? "Real" : "Float64";
        case Type::Boolean: return "Boolean";
        case Type::Int32: return version == FmiVersion::v2 ? "Integer" : "Int32";
        case Type::String: return "String";
    }
    return "?";
}

const char* to_string(FmiVersion version) { return version == FmiVersion::v2 ? "2.0" : "3.0"; }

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
        case Variability::discrete: return "discrete";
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

std::string interface_guid(const ModelInfo& info, FmiVersion version) {
    std::string key = info.model_identifier + "\n" + to_string(version) + "\n";
    for (const Variable& v : info.variables) {
        key += std::to_string(v.vr);
        key += '\x1f';
        key += v.name;
        key += '\x1f';
        key += type_name(v.type, version);
        key += '\x1f';
        key += to_string(v.causality);
        key += '\x1f';
        key += to_string(v.variability);
        key += '\x1f';
        key += v.unit;
        key += '\x1f';
        if (v.min) key += shortest(*v.min);
        key += '\x1f';
        if (v.max) key += shortest(*v.max);
        key += '\n';
    }
    if (version != FmiVersion::v2) {  // the independent variable exists from FMI 3.0 on
        key += std::to_string(info.time_vr) + '\x1f' + info.time_name + '\x1f' + type_name(Type::Float64, version) +
               "\x1f" "independent" "\x1f" "continuous" "\x1f" "s\n";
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

long index_of(const ModelInfo& info, unsigned vr) {
    for (std::size_t i = 0; i < info.variables.size(); ++i)
        if (info.variables[i].vr == vr) return static_cast<long>(i);
    return -1;
}

std::string xml_escape(const std::string& s) {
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

std::string xml_shared_sections(const ModelInfo& info) {
    const auto esc = xml_escape;
    const auto num = shortest;
    std::string x = "  <UnitDefinitions>\n";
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
    return x;
}

std::string xml_value_attributes(const Variable& v) {
    std::string x;
    if (v.type == Type::Float64) {
        if (!v.unit.empty()) x += " unit=\"" + xml_escape(v.unit) + "\"";
        if (!v.display_unit.empty()) x += " displayUnit=\"" + xml_escape(v.display_unit) + "\"";
    }
    if (v.min) x += " min=\"" + value_text(v, *v.min) + "\"";
    if (v.max) x += " max=\"" + value_text(v, *v.max) + "\"";
    if (v.has_start()) x += " start=\"" + xml_escape(start_text(v)) + "\"";
    return x;
}

std::string value_text(const Variable& v, double x) {
    switch (v.type) {
        case Type::Boolean: return x != 0.0 ? "true" : "false";
        case Type::Int32: return integer(x);
        case Type::Float64:
        case Type::String: break;
    }
    return shortest(x);
}

std::string start_text(const Variable& v) {
    if (!v.has_start()) return "";
    return v.type == Type::String ? v.start_text : value_text(v, v.start);
}

}  // namespace fmicore
