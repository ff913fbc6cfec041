"""Rod-rotor physics of a dual-axis MEMS gyroscope and its reduced-order models.

Sub-packages, each importing only from the ones before it (``docs/architecture.md``):

* :mod:`reduced_order.physics` — the full-order device: design, exact rod-rotor modes,
  gyroscopic coupling from the modal fields, imperfect devices, electrostatics, FE check;
* :mod:`reduced_order.models` — the reduced-order :class:`ModalModel`, its reductors, the exact
  stepper, the python-control systems and the discrete-time electronics;
* :mod:`reduced_order.analysis` — python-control analysis and loop design, figures;
* :mod:`reduced_order.studies` — calibration and Monte Carlo.

Beside them, declared once: :mod:`~reduced_order.signals` (every signal interface),
:mod:`~reduced_order.constants` and :mod:`~reduced_order.version`. This top level re-exports the
numpy/scipy-only core; the python-control layers are imported where they are used.

>>> from reduced_order import preset, symmetric_modal_model
>>> model = symmetric_modal_model(preset("paper"))
>>> [round(f) for f in model.natural_frequencies_hz]
[14700, 16250, 16250, 25200]
"""

from .models.modal_model import INPUT_NAMES, RATE_NAMES, STATE_NAMES, ModalModel
from .models.reductors import (
    imperfect_modal_model,
    modal_model_from_analysis,
    symmetric_modal_model,
)
from .physics.design import Design, RotorMassProperties, SectionProperties, section_properties
from .physics.modes import FAMILIES, ModalAnalysis, Mode, family, modal_analysis
from .physics.presets import MEASURED_HZ, PRESETS, preset
from .version import __version__

__all__ = [
    "__version__",
    "Design", "RotorMassProperties", "SectionProperties", "section_properties",
    "FAMILIES", "ModalAnalysis", "Mode", "family", "modal_analysis",
    "MEASURED_HZ", "PRESETS", "preset",
    "INPUT_NAMES", "RATE_NAMES", "STATE_NAMES", "ModalModel",
    "symmetric_modal_model", "modal_model_from_analysis", "imperfect_modal_model",
]
