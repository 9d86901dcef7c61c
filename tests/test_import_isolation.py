"""The compute tier imports without Qt, napari or matplotlib."""

import subprocess
import sys

BLOCKER = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('PyQt5', 'PyQt6', 'PySide2', 'PySide6', 'qtpy', 'napari', 'magicgui', 'matplotlib'):
            raise ImportError('blocked ' + name)
        return None
sys.meta_path.insert(0, Block())
import smlm_drift, smlm_drift.cli.main, smlm_drift._napari.layers
print('ok', smlm_drift.__version__)
"""


def test_import_without_gui_stack():
    proc = subprocess.run([sys.executable, "-c", BLOCKER], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("ok")
