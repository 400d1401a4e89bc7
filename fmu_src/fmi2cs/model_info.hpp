// The FMI 2.0 side of the model description: the XML writer and the GUID. The table types are the
// version-neutral ones of fmicore/model_info.hpp (also reachable as fmi2cs::ModelInfo, ...).
#pragma once

#include <string>

#include "../fmicore/model_info.hpp"

namespace fmi2cs {

using namespace fmicore;  // NOLINT: the table types are shared by both FMI versions

/// The FMI 2.0 GUID of the table (fmicore::interface_guid for version 2.0).
std::string interface_guid(const ModelInfo& info);

/// Writes modelDescription.xml for the table (FMI 2.0 Co-Simulation).
std::string model_description_xml(const ModelInfo& info);

}  // namespace fmi2cs
