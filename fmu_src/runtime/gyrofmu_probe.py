"""What a Python offers an FMU of this project: the fields of its runtime configuration.

Two uses, one source:

* :func:`fmu_src.runtime.python_config_text` writes :func:`config_lines` of the building
  interpreter to ``resources/gyrofmu_python.cfg``;
* shipped as ``resources/gyrofmu_probe.py``, the FMU's binary runs it as a script in a short
  subprocess (``python -I -X utf8 gyrofmu_probe.py``) to judge an interpreter before it loads
  anything of it into a C host. The script prints the same ``key=value`` lines and one
  ``missing=<module> (<why>)`` line per package the slaves need that does not import.

Standard library only, and written so that an older Python still prints its ``version`` line
(the binary then says which version it found).
"""

import os
import site
import sys
import sysconfig

#: the packages every slave imports
NEEDED = ("numpy", "scipy")


def libpython() -> str:
    """Path of this interpreter's shared libpython ('' if Python is linked statically)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return ""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name and os.path.isfile(os.path.join(libdir, name)):
            return os.path.join(libdir, name)
    return ""


def config_lines() -> list:
    """The configuration fields of this interpreter, as ``key=value`` lines.

    ``version`` (major.minor), ``libpython``, ``home`` (``sys.base_prefix``), ``executable``
    (``sys.executable``) and one ``site`` line per existing site-packages directory.
    """
    sites = [p for p in site.getsitepackages() if os.path.isdir(p)]
    return [f"version={sys.version_info[0]}.{sys.version_info[1]}", f"libpython={libpython()}",
            f"home={sys.base_prefix}", f"executable={sys.executable}",
            *(f"site={p}" for p in sites)]


def missing() -> list:
    """``missing=`` lines for the needed packages that do not import here."""
    lines = []
    for name in NEEDED:
        try:
            __import__(name)
        except Exception as e:  # a broken installation is as unusable as none
            lines.append(f"missing={name} ({type(e).__name__}: {e})".replace("\n", " "))
    return lines


if __name__ == "__main__":
    # the version first, on its own: what an older Python fails at afterwards does not hide it
    print(f"version={sys.version_info[0]}.{sys.version_info[1]}", flush=True)
    print("\n".join(config_lines()[1:] + missing()))
