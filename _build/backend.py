"""The build backend: setuptools, with the package's folders discovered, not listed.

The repository root is the package ``auvtrack`` (docs/architecture.md). setuptools' own discovery
(``packages.find``) names what it finds after the folders (``blocks``, ``plant``, ...), not
``auvtrack.blocks``, and a ``setup.py`` would be a loose module at the root. So this backend
hands setuptools every folder below the root that holds an ``__init__.py`` (outside the
folders that are not the package), named under ``auvtrack``. Everything else is setuptools'
own PEP 517 backend, editable installs included, except where it builds: in a temporary folder,
removed afterwards, not in a ``build/`` folder of the source tree (a ``build/lib/auvtrack``
copy there would be a second, stale package beside the sources).
"""

import contextlib
import tempfile
from pathlib import Path

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F401,F403 - the PEP 517 hooks, as setuptools gives them

ROOT = Path(__file__).resolve().parent.parent
#: Folders of the repository that are not part of the installed package.
NOT_PACKAGE = {"tests", "examples", "docs", "_build", "build", "dist", "results"}


def discover_packages(root=ROOT):
    """``["auvtrack", "auvtrack.blocks", ...]``: the root and every package folder below it."""
    found = ["auvtrack"]
    for init in sorted(root.rglob("__init__.py")):
        rel = init.parent.relative_to(root)
        if not rel.parts or rel.parts[0] in NOT_PACKAGE or any(p.startswith(".") or p.endswith(".egg-info")
                                                                 for p in rel.parts):
            continue
        found.append(".".join(("auvtrack",) + rel.parts))
    return found


class _Backend(_setuptools._BuildMetaBackend):
    #: setuptools' ``build_base`` while a hook runs (a temporary folder), None outside one
    build_base = None

    def run_setup(self, setup_script="setup.py"):
        from setuptools import setup

        options = {"build": {"build_base": self.build_base}} if self.build_base else {}
        setup(packages=discover_packages(), package_dir={"auvtrack": "."}, options=options)

    @contextlib.contextmanager
    def building_outside_the_tree(self):
        """While it lasts, setuptools builds in a temporary folder (removed afterwards)."""
        with tempfile.TemporaryDirectory(prefix="auvtrack-build-") as folder:
            self.build_base = folder
            try:
                yield folder
            finally:
                self.build_base = None


_backend = _Backend()


def _outside_the_tree(hook):
    def run(*args, **kwargs):
        with _backend.building_outside_the_tree():
            return hook(*args, **kwargs)

    run.__name__, run.__doc__ = hook.__name__, hook.__doc__
    return run


get_requires_for_build_wheel = _backend.get_requires_for_build_wheel
get_requires_for_build_sdist = _backend.get_requires_for_build_sdist
prepare_metadata_for_build_wheel = _outside_the_tree(_backend.prepare_metadata_for_build_wheel)
build_wheel = _outside_the_tree(_backend.build_wheel)
build_sdist = _backend.build_sdist
get_requires_for_build_editable = _backend.get_requires_for_build_editable
prepare_metadata_for_build_editable = _outside_the_tree(_backend.prepare_metadata_for_build_editable)
build_editable = _outside_the_tree(_backend.build_editable)
