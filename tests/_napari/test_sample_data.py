"""Item 9: the sample data ship inside the package (package data), so they work from an installed wheel."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from smlm_drift._napari.sample_data import BEADS_SAMPLE, beads_sample, sample_file

REPO_ROOT = Path(__file__).resolve().parents[2]
BEADS_LOCALIZATIONS = 4960  # the published table (SOURCE.md next to it)


def test_bead_sample_is_package_data():
    import smlm_drift

    path = Path(str(sample_file(*BEADS_SAMPLE)))
    assert path.is_file() and Path(smlm_drift.__file__).resolve().parent in path.resolve().parents
    assert (path.parent / "SOURCE.md").is_file()
    layers = beads_sample()
    assert [kind for _, _, kind in layers] == ["image", "points"]
    assert len(layers[1][0]) == BEADS_LOCALIZATIONS


def test_missing_sample_file_names_the_file_and_the_fix():
    with pytest.raises(FileNotFoundError, match="samples/nothing/here.csv.*reinstall napari-smlm-drift"):
        sample_file("nothing", "here.csv")


def test_samples_open_in_a_viewer(make_napari_viewer):
    from smlm_drift._napari.layers import level_zero
    from smlm_drift._napari.results import TRUTH_KEY

    viewer = make_napari_viewer()
    viewer.open_sample("napari-smlm-drift", "beads")
    assert [layer.name for layer in viewer.layers] == ["beads render", "beads"]
    render = viewer.layers["beads render"]
    image = level_zero(render.data)
    assert render.multiscale  # 4097 x 3952 px
    spots = image[image > 0.01 * image.max()]
    assert np.mean(spots >= render.contrast_limits[1] / 2) >= 0.5  # sparse beads not nearly black
    viewer.open_sample("napari-smlm-drift", "thesis")
    assert TRUTH_KEY in viewer.layers["thesis sim"].metadata


@pytest.mark.slow
def test_the_wheel_ships_the_sample_and_it_loads_from_an_install(tmp_path):
    """Build the wheel (from a copy of the sources, so the checkout gains no build folder), install it into a
    folder of its own and load the bead sample from there."""
    source = tmp_path / "source"
    shutil.copytree(REPO_ROOT / "src", source / "src", symlinks=True,
                    ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    for name in ("pyproject.toml", "README.md", "napari.yaml"):
        shutil.copy2(REPO_ROOT / name, source / name)
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels),
                            str(source)], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    (wheel,) = wheels.glob("napari_smlm_drift-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    folder, name = BEADS_SAMPLE
    assert f"smlm_drift/_napari/samples/{folder}/{name}" in names
    assert f"smlm_drift/_napari/samples/{folder}/SOURCE.md" in names
    assert "smlm_drift/napari.yaml" in names
    site = tmp_path / "site"
    install = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site),
                              str(wheel)], capture_output=True, text=True)
    assert install.returncode == 0, install.stderr
    probe = (
        "import sys; sys.path.insert(0, sys.argv[1]); import smlm_drift; "
        "assert smlm_drift.__file__.startswith(sys.argv[1]), smlm_drift.__file__; "
        "from smlm_drift._napari.sample_data import beads_sample; print(len(beads_sample()[1][0]))"
    )
    run = subprocess.run([sys.executable, "-c", probe, str(site)], capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert int(run.stdout.strip()) == BEADS_LOCALIZATIONS
