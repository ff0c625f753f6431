"""A tuned controller exported to fly: portable C (and plain Python) that is the kernel's sampled
controller bit for bit, with its constants, a build, a replay check and a Simulink template
(docs/EXPORT.md).

    config      the controller's constants from parameters and model options; ExportError
    controller  SampledController: the controller in plain Python (no numba)
    native      the exported C compiled and loaded with ctypes (NativeController)
    lockstep    the controller flown on HeliTune's plant beside the kernel: the proof of sameness
    bundle      the files of an export (export_for_preset, export_for_params)
    c/          the C sources the export copies
"""

from .bundle import ControllerExport, export_for_params, export_for_preset
from .config import ControllerConfig, ExportError, controller_config, sampled_options
from .controller import Outputs, SampledController

__all__ = ["ControllerConfig", "ControllerExport", "ExportError", "Outputs", "SampledController", "controller_config",
           "export_for_params", "export_for_preset", "sampled_options"]
