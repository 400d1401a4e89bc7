#include "table_slave.hpp"

#include <cmath>
#include <cstring>

namespace fmicore {
namespace {

constexpr char kMagic[8] = {'T', 'A', 'B', 'L', 'E', 'V', '0', '1'};

struct Head {
    char magic[8];
    std::uint64_t n_values;
    std::uint64_t text_bytes;  // the Strings: per String variable a uint64 length and its bytes
};

}  // namespace

TableSlave::TableSlave(const ModelInfo& info) : info_(info) { reset_values(); }

void TableSlave::reset_values() {
    values_.assign(info_.variables.size(), 0.0);
    texts_.assign(info_.variables.size(), std::string());
    for (std::size_t i = 0; i < info_.variables.size(); ++i) {
        const Variable& v = info_.variables[i];
        if (!v.has_start()) continue;
        if (v.type == Type::String)
            texts_[i] = v.start_text;
        else
            values_[i] = v.start;
    }
}

bool TableSlave::is_start(const ModelInfo& info, const std::vector<double>& values,
                          const std::vector<std::string>& texts, unsigned vr) {
    const Variable& v = info.variables[vr];
    return v.type == Type::String ? texts[vr] == v.start_text : values[vr] == v.start;
}

std::size_t TableSlave::table_size() const {
    std::size_t n = sizeof(Head) + sizeof(double) * values_.size();
    for (std::size_t i = 0; i < info_.variables.size(); ++i)
        if (info_.variables[i].type == Type::String) n += sizeof(std::uint64_t) + texts_[i].size();
    return n;
}

std::size_t TableSlave::state_size() const { return table_size() + extra_size(); }

void TableSlave::save_state(unsigned char* out) const {
    Head h;
    std::memset(&h, 0, sizeof h);
    std::memcpy(h.magic, kMagic, sizeof kMagic);
    h.n_values = values_.size();
    h.text_bytes = table_size() - sizeof(Head) - sizeof(double) * values_.size();
    std::memcpy(out, &h, sizeof h);
    unsigned char* p = out + sizeof h;
    std::memcpy(p, values_.data(), sizeof(double) * values_.size());
    p += sizeof(double) * values_.size();
    for (std::size_t i = 0; i < info_.variables.size(); ++i) {
        if (info_.variables[i].type != Type::String) continue;
        const std::uint64_t len = texts_[i].size();
        std::memcpy(p, &len, sizeof len);
        p += sizeof len;
        std::memcpy(p, texts_[i].data(), texts_[i].size());
        p += texts_[i].size();
    }
    save_extra(p);
}

bool TableSlave::load_state(const unsigned char* in, std::size_t size, bool initialized, std::string& error) {
    Head h;
    if (size < sizeof h) {
        error = "state of " + std::to_string(size) + " bytes is shorter than its header";
        return false;
    }
    std::memcpy(&h, in, sizeof h);
    if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0 || h.n_values != values_.size()) {
        error = "not a state of this model's variable table";
        return false;
    }
    const std::size_t fixed = sizeof h + sizeof(double) * values_.size();
    if (size < fixed || h.text_bytes > size - fixed) {
        error = "state of " + std::to_string(size) + " bytes is too short for its variables";
        return false;
    }
    std::vector<double> values(values_.size());
    std::memcpy(values.data(), in + sizeof h, sizeof(double) * values.size());
    for (std::size_t i = 0; i < values.size(); ++i) {
        const Variable& v = info_.variables[i];
        if (v.type != Type::String && !std::isfinite(values[i])) {
            error = v.name + " is not finite";
            return false;
        }
        if ((v.type == Type::Int32 && (values[i] != std::floor(values[i]) || std::fabs(values[i]) > 2147483647.0)) ||
            (v.type == Type::Boolean && values[i] != 0.0 && values[i] != 1.0)) {
            error = v.name + " has an invalid value";
            return false;
        }
    }
    std::vector<std::string> texts(values_.size());
    const unsigned char* p = in + fixed;
    const unsigned char* text_end = p + h.text_bytes;
    for (std::size_t i = 0; i < info_.variables.size(); ++i) {
        if (info_.variables[i].type != Type::String) continue;
        std::uint64_t len = 0;
        if (static_cast<std::size_t>(text_end - p) < sizeof len) {
            error = "the String values of the state are cut short";
            return false;
        }
        std::memcpy(&len, p, sizeof len);
        p += sizeof len;
        if (len > static_cast<std::uint64_t>(text_end - p)) {
            error = "the String values of the state are cut short";
            return false;
        }
        texts[i].assign(reinterpret_cast<const char*>(p), static_cast<std::size_t>(len));
        p += len;
    }
    if (p != text_end) {
        error = "the String values of the state have trailing bytes";
        return false;
    }
    if (!load_extra(values, texts, text_end, size - static_cast<std::size_t>(text_end - in), initialized, error))
        return false;
    values_.swap(values);
    texts_.swap(texts);
    return true;
}

}  // namespace fmicore
