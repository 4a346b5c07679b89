"""The library imports without pybullet and exports what the README promises."""

from __future__ import annotations

import pkgutil
import subprocess
import sys
from pathlib import Path

import topo_nav

ROOT = Path(topo_nav.__file__).parent


def _all_modules() -> list[str]:
    """Every module and subpackage of topo_nav, found on disk (not from an import)."""
    names = ["topo_nav"]
    for info in pkgutil.walk_packages([str(ROOT)], prefix="topo_nav."):
        names.append(info.name)
    return names


def test_module_list_sees_every_file():
    # walk_packages must find each .py file under topo_nav/ (a missing __init__.py hides a
    # folder from it, and then from the import test below)
    on_disk = {
        ".".join(("topo_nav", *p.relative_to(ROOT).with_suffix("").parts)).removesuffix(
            ".__init__"
        )
        for p in ROOT.rglob("*.py")
    }
    assert on_disk == set(_all_modules())
    assert {"topo_nav.homing.laws", "topo_nav.nav.navigate", "topo_nav.paper.study"} <= on_disk


def test_every_module_imports_without_pybullet():
    # A meta-path finder that refuses pybullet and the simulator: every module of the library
    # must import, and none may pull pybullet in.
    code = (
        "import importlib, sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('pybullet', 'pybullet_data', 'sim'):\n"
        "            raise ImportError('blocked ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        f"for name in {_all_modules()!r}:\n"
        "    importlib.import_module(name)\n"
        "assert 'pybullet' not in sys.modules\n"
        "print('ok', len(sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")


def test_public_api():
    for name in ("bearing_of_column", "column_of_bearing", "extract_features", "match_features",
                 "reject_outliers", "homing_vector"):
        assert callable(getattr(topo_nav, name)), name
    assert set(topo_nav.METHODS) >= {"ssvs", "hsvs", "sovs", "bovs", "sbvs", "alv"}
    for name in topo_nav.__all__:
        assert hasattr(topo_nav, name), name
