#include "model_info.hpp"

namespace fmi2cs {

std::string interface_guid(const ModelInfo& info) { return fmicore::interface_guid(info, FmiVersion::v2); }

namespace {

std::string esc(const std::string& s) { return fmicore::xml_escape(s); }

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

    x += fmicore::xml_shared_sections(info);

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
        x += type_name(v.type, FmiVersion::v2);
        x += fmicore::xml_value_attributes(v);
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
                x += std::to_string(index_of(info, v.initial_dependencies[k]) + 1);  // 1-based index
            }
            x += "\"";
        }
        x += "/>\n";
    }
    x += "    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n";
    return x;
}

}  // namespace fmi2cs
