// The FMI 3.0 side of the model description: the XML writer and the instantiation token, from the
// same version-neutral table as the FMI 2.0 one (fmicore/model_info.hpp).
#pragma once

#include <string>

#include "../fmicore/model_info.hpp"

namespace fmi3cs {

/// The FMI 3.0 instantiationToken of the table (fmicore::interface_guid for version 3.0).
std::string instantiation_token(const fmicore::ModelInfo& info);

/// Writes modelDescription.xml for the table (FMI 3.0 Co-Simulation, Float64/Boolean scalars).
std::string model_description_xml(const fmicore::ModelInfo& info);

}  // namespace fmi3cs
