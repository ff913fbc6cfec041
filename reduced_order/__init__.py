"""Rod-rotor physics of a dual-axis MEMS gyroscope and its reduced-order models.

The physics modules (:mod:`~reduced_order.design`, :mod:`~reduced_order.tether`,
:mod:`~reduced_order.modes`, :mod:`~reduced_order.presets`, :mod:`~reduced_order.coupling`,
:mod:`~reduced_order.rom`) need only numpy and scipy; the python-control layers
(:mod:`~reduced_order.statespace`, :mod:`~reduced_order.analysis`, :mod:`~reduced_order.loops`)
are imported on demand.
"""

from .design import Design, RotorMassProperties, SectionProperties, section_properties
from .modes import FAMILIES, ModalAnalysis, Mode, family, modal_analysis
from .presets import MEASURED_HZ, PRESETS, preset
from .rom import INPUT_NAMES, RATE_NAMES, STATE_NAMES, ModalModel

__all__ = [
    "Design", "RotorMassProperties", "SectionProperties", "section_properties",
    "FAMILIES", "ModalAnalysis", "Mode", "family", "modal_analysis",
    "MEASURED_HZ", "PRESETS", "preset",
    "INPUT_NAMES", "RATE_NAMES", "STATE_NAMES", "ModalModel",
]
__version__ = "0.1.0"
