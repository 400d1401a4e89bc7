#include "model_info.hpp"

namespace fmi3cs {

using fmicore::Causality;
using fmicore::FmiVersion;
using fmicore::Initial;
using fmicore::ModelInfo;
using fmicore::Variable;

namespace {

std::string esc(const std::string& s) { return fmicore::xml_escape(s); }
const char* boolstr(bool b) { return b ? "true" : "false"; }

}  // namespace

std::string instantiation_token(const ModelInfo& info) { return fmicore::interface_guid(info, FmiVersion::v3); }

std::string model_description_xml(const ModelInfo& info) {
    std::string x;
    x += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
    x += "<fmiModelDescription\n  fmiVersion=\"3.0\"\n  modelName=\"" + esc(info.model_name) + "\"\n";
    x += "  instantiationToken=\"" + instantiation_token(info) + "\"\n";
    x += "  description=\"" + esc(info.description) + "\"\n";
    x += "  author=\"" + esc(info.author) + "\"\n";
    x += "  version=\"" + esc(info.version) + "\"\n";
    if (!info.license.empty()) x += "  license=\"" + esc(info.license) + "\"\n";
    x += "  generationTool=\"" + esc(info.generation_tool) + "\"\n";
    x += "  variableNamingConvention=\"structured\">\n";
    x += "  <CoSimulation\n    modelIdentifier=\"" + esc(info.model_identifier) + "\"\n";
    x += "    needsExecutionTool=\"false\"\n    canBeInstantiatedOnlyOncePerProcess=\"false\"\n";
    x += std::string("    canGetAndSetFMUState=\"") + boolstr(info.can_get_and_set_state) + "\"\n";
    x += std::string("    canSerializeFMUState=\"") + boolstr(info.can_serialize_state) + "\"\n";
    x += "    providesDirectionalDerivatives=\"false\"\n    providesAdjointDerivatives=\"false\"\n";
    x += "    providesPerElementDependencies=\"false\"\n";
    x += std::string("    canHandleVariableCommunicationStepSize=\"") + boolstr(info.can_handle_variable_step) +
         "\"\n";
    x += "    maxOutputDerivativeOrder=\"0\"\n    providesIntermediateUpdate=\"false\"\n";
    x += "    mightReturnEarlyFromDoStep=\"false\"\n    canReturnEarlyAfterIntermediateUpdate=\"false\"\n";
    x += "    hasEventMode=\"false\"\n    providesEvaluateDiscreteStates=\"false\"/>\n";

    x += fmicore::xml_shared_sections(info);

    x += "  <ModelVariables>\n";
    x += "    <Float64 name=\"" + esc(info.time_name) + "\" valueReference=\"" + std::to_string(info.time_vr) +
         "\" description=\"simulation time\" causality=\"independent\" variability=\"continuous\" unit=\"s\"/>\n";
    for (const Variable& v : info.variables) {
        x += std::string("    <") + fmicore::type_name(v.type, FmiVersion::v3) + " name=\"" + esc(v.name) +
             "\" valueReference=\"" + std::to_string(v.vr) + "\" description=\"" + esc(v.description) +
             "\" causality=\"" + to_string(v.causality) + "\" variability=\"" + to_string(v.variability) + "\"";
        if (v.initial != Initial::none) x += std::string(" initial=\"") + to_string(v.initial) + "\"";
        if (v.type == fmicore::Type::String) {  // FMI 3.0: the start value of a String is an element
            if (v.has_start())
                x += "><Start value=\"" + esc(v.start_text) + "\"/></String>\n";
            else
                x += "/>\n";
            continue;
        }
        x += fmicore::xml_value_attributes(v);
        x += "/>\n";
    }
    x += "  </ModelVariables>\n";

    // outputs at communication points depend on the state only, not directly on the inputs
    x += "  <ModelStructure>\n";
    for (const Variable& v : info.variables)
        if (v.causality == Causality::output)
            x += "    <Output valueReference=\"" + std::to_string(v.vr) + "\" dependencies=\"\"/>\n";
    for (const Variable& v : info.variables) {
        if (v.causality != Causality::output || v.initial != Initial::calculated) continue;
        x += "    <InitialUnknown valueReference=\"" + std::to_string(v.vr) + "\"";
        if (!v.depends_on_all) {
            x += " dependencies=\"";
            for (std::size_t k = 0; k < v.initial_dependencies.size(); ++k) {
                if (k) x += ' ';
                x += std::to_string(v.initial_dependencies[k]);
            }
            x += "\"";
        }
        x += "/>\n";
    }
    x += "  </ModelStructure>\n</fmiModelDescription>\n";
    return x;
}

}  // namespace fmi3cs
