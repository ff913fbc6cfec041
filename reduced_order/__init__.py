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
numpy/scipy-only core, each name imported on first use; the python-control layers are imported
where they are used.

>>> from reduced_order import preset, symmetric_modal_model
>>> model = symmetric_modal_model(preset("paper"))
>>> [round(f) for f in model.natural_frequencies_hz]
[14700, 16250, 16250, 25200]
"""

import importlib
from typing import Any

from .version import __version__

#: the re-exported names and the module each comes from, imported on first use (PEP 562), so
#: that ``import reduced_order.physics.design`` (the CLI's option parser) does not load scipy
_EXPORTS = {
    **dict.fromkeys(("INPUT_NAMES", "RATE_NAMES", "STATE_NAMES", "ModalModel"),
                    "models.modal_model"),
    **dict.fromkeys(("imperfect_modal_model", "modal_model_from_analysis",
                     "symmetric_modal_model"), "models.reductors"),
    **dict.fromkeys(("Design", "RotorMassProperties", "SectionProperties",
                     "section_properties"), "physics.design"),
    **dict.fromkeys(("FAMILIES", "ModalAnalysis", "Mode", "family", "modal_analysis"),
                    "physics.modes"),
    **dict.fromkeys(("MEASURED_HZ", "PRESETS", "preset"), "physics.presets"),
}
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
