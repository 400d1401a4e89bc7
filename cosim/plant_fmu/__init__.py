"""One instance of the AUV plant FMU behind preallocated buffers (the master's importer).

:class:`PlantFMU` owns one FMU instance (the unzipped folder, the shared library, the FMI
state machine) behind a context manager, looks value references up once and moves values
through preallocated ctypes buffers with the low-level functions fmpy loaded. It opens an
FMI 2.0 or an FMI 3.0 Co-Simulation FMU: ``PlantFMU(path)`` reads ``fmiVersion`` from the
file's modelDescription.xml and gives a :class:`PlantFMU2` (``fmi2SetReal`` /
``fmi2DoStep`` / ``fmi2GetReal``) or a :class:`PlantFMU3` (``fmi3SetFloat64`` /
``fmi3DoStep`` / ``fmi3GetFloat64``); the base class holds everything else. Every failure
(an fmpy ``FMICallException`` or an error status) becomes :class:`cosim.errors.FMUError` in
:meth:`PlantFMU._to_fmu_error`, carrying the FMU's recent log lines.
"""

from cosim.plant_fmu.base import PlantFMU, fmi_version_of
from cosim.plant_fmu.fmi2 import PlantFMU2
from cosim.plant_fmu.fmi3 import PlantFMU3

__all__ = ["PlantFMU", "PlantFMU2", "PlantFMU3", "fmi_version_of"]
