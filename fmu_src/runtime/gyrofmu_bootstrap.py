"""Loads the slave class of one FMU; executed by the FMU's binary (``fmi2_bridge.c``) once per
process and FMU, with ``load`` called with the FMU's ``resources/`` directory and the GUID the
host passed to ``fmi2Instantiate``.

The slave module and its vendored packages carry names unique to the FMU's content and version
(``fmu_src.fmu_builder``), so they are imported with the ordinary import system: the slave module
is imported once, stays in ``sys.modules`` under that name, and later instances (also of another
extraction of the same FMU) reuse it. ``resources/`` is on ``sys.path`` only during that import.
A Python without numpy or scipy (which every slave imports) fails with a message that says what
to install.

Standard library only; shipped as ``resources/gyrofmu_bootstrap.py``.
"""

import importlib
import json
import sys

#: the packages every slave needs from the Python it runs on
NEEDED = ("numpy", "scipy")


def load(resources: str, guid: str) -> type:
    """The slave class named in ``resources/gyrofmu_slave.json``, its module imported once.

    Parameters
    ----------
    resources : str
        The FMU's ``resources/`` directory.
    guid : str
        The GUID the host passed; it must be this FMU's.

    Returns
    -------
    type
        The slave class, with ``_fmi_guid`` set.
    """
    with open(f"{resources}/gyrofmu_slave.json", encoding="utf-8") as f:
        spec = json.load(f)
    if guid != spec["guid"]:
        raise ValueError(f"GUID {guid!r} is not this FMU's ({spec['guid']!r})")
    module = sys.modules.get(spec["module"])
    if module is None:
        sys.path.insert(0, resources)
        try:
            module = importlib.import_module(spec["module"])
        except ImportError as e:
            package = (e.name or "").partition(".")[0]
            if package not in NEEDED:
                raise
            raise ImportError(f"{package} is not importable in this Python ({sys.executable}: "
                              f"{e}): pip install {' '.join(NEEDED)}", name=e.name) from e
        finally:
            if resources in sys.path:
                sys.path.remove(resources)
            sys.path_importer_cache.pop(resources, None)
    cls = getattr(module, spec["class"])
    cls._fmi_guid = spec["guid"]
    return cls
