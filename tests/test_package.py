"""The library imports without pybullet and exports what the README promises."""

from __future__ import annotations

import subprocess
import sys


def test_topo_nav_imports_without_pybullet():
    # A meta-path finder that refuses pybullet: importing topo_nav (and its public API) must work.
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('pybullet', 'pybullet_data', 'sim'):\n"
        "            raise ImportError('blocked ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "import topo_nav, topo_nav.homing.laws, topo_nav.homing.outliers\n"
        "import topo_nav.homing.features\n"
        "import topo_nav.homing.panorama, topo_nav.homing.drive, topo_nav.paper.pointworld\n"
        "assert 'pybullet' not in sys.modules\n"
        "print('ok', len(topo_nav.__all__))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")


def test_public_api():
    import topo_nav

    for name in ("bearing_of_column", "column_of_bearing", "extract_features", "match_features",
                 "reject_outliers", "homing_vector"):
        assert callable(getattr(topo_nav, name)), name
    assert set(topo_nav.METHODS) >= {"ssvs", "hsvs", "sovs", "bovs", "sbvs", "alv"}
