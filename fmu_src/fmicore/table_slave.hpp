// A Slave whose variables live in two arrays indexed like the variable table: every Float64,
// Int32 and Boolean value as a double (exact for Int32 and Boolean), every String as text. The
// serialized state is that table part followed by the model's own bytes (extra_*), so a binding
// writes only what is not a variable (a rule base, a built path). Used by the controller and the
// mission bindings; the plant keeps its own trivially copyable state.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "slave.hpp"

namespace fmicore {

class TableSlave : public Slave {
public:
    explicit TableSlave(const ModelInfo& info);

    void set_float64(std::size_t index, double value) override { values_[index] = value; }
    void set_boolean(std::size_t index, bool value) override { values_[index] = value ? 1.0 : 0.0; }
    void set_int32(std::size_t index, std::int32_t value) override { values_[index] = value; }
    void set_string(std::size_t index, const char* value) override { texts_[index] = value; }
    double get_float64(std::size_t index) const override { return values_[index]; }
    bool get_boolean(std::size_t index) const override { return values_[index] != 0.0; }
    std::int32_t get_int32(std::size_t index) const override { return static_cast<std::int32_t>(values_[index]); }
    const char* get_string(std::size_t index) const override { return texts_[index].c_str(); }

    std::size_t state_size() const override;
    void save_state(unsigned char* out) const override;
    bool load_state(const unsigned char* in, std::size_t size, bool initialized, std::string& error) override;

    /// Whether variable vr of a table part (values, texts) has its start value.
    static bool is_start(const ModelInfo& info, const std::vector<double>& values,
                         const std::vector<std::string>& texts, unsigned vr);

protected:
    /// The model's bytes after the table part, their size, and their check-and-restore (all or
    /// nothing: on false nothing of the slave changed) given the table part of the same state.
    virtual std::size_t extra_size() const = 0;
    virtual void save_extra(unsigned char* out) const = 0;
    virtual bool load_extra(const std::vector<double>& values, const std::vector<std::string>& texts,
                            const unsigned char* in, std::size_t size, bool initialized, std::string& error) = 0;

    /// Every variable back to its start value (outputs and inputs without one: 0, "").
    void reset_values();
    /// Whether a parameter still has its start value (for "this option is not used by ..." checks),
    /// in the slave or in the table part of a state about to be loaded.
    bool at_start(unsigned vr) const { return is_start(info_, values_, texts_, vr); }


    const ModelInfo& info_;
    std::vector<double> values_;
    std::vector<std::string> texts_;

private:
    std::size_t table_size() const;
};

}  // namespace fmicore
