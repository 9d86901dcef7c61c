"""The installed plugin manifest is valid and lists what the package provides."""

import subprocess
import sys
from pathlib import Path

import pytest

npe2 = pytest.importorskip("npe2")


def test_npe2_validate_installed_manifest():
    proc = subprocess.run(
        [sys.executable, "-m", "npe2", "validate", "napari-smlm-drift"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "valid" in proc.stdout


def test_manifest_is_the_repo_root_file_and_commands_import():
    from importlib import import_module

    pm = npe2.PluginManifest.from_distribution("napari-smlm-drift")
    root = Path(__file__).resolve().parents[1] / "napari.yaml"
    assert npe2.PluginManifest.from_file(root).name == pm.name
    for command in pm.contributions.commands:
        module, _, attr = command.python_name.partition(":")
        assert callable(getattr(import_module(module), attr)), command.id
