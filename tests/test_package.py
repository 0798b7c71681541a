"""Package surface: public names of DESIGN.md §9 and the data folder the tests read."""

from __future__ import annotations

import subprocess
import sys

import pytest

import mocap_gpdm
import mocap_gpdm.geometry as geometry

DESIGN_NAMES = [
    "quaternion_product",
    "quaternion_from_euler",
    "euler_from_quaternion",
    "quaternion_from_matrix",
    "matrix_from_quaternion",
    "dual_quaternion_from_rotation_translation",
    "rotation_translation_from_dual_quaternion",
    "dual_quaternion_product",
    "arc_distance",
    "mag_distance",
    "central_projection",
    "central_projection_inverse",
]


def test_design_names_are_public():
    for name in DESIGN_NAMES:
        assert name in geometry.__all__, name
        assert callable(getattr(geometry, name))


def test_all_names_exist():
    for name in geometry.__all__:
        assert hasattr(geometry, name), name
    assert mocap_gpdm.__version__


def test_shared_data_folder_has_the_clips(mocap_data):
    assert (mocap_data / "SOURCES.md").is_file()
    assert any(mocap_data.glob("bvh/*.bvh"))


def test_clip_types_live_in_core_and_are_re_exported():
    import importlib

    import mocap_gpdm.core as core
    import mocap_gpdm.io as io

    for name in ("Clip", "Skeleton"):
        assert getattr(io, name) is getattr(core, name)
        assert name in io.__all__
    with pytest.raises(ModuleNotFoundError):  # one place for them: the old module is gone
        importlib.import_module("mocap_gpdm.io.skeleton")


@pytest.mark.parametrize(
    ("module", "absent"),
    [("mocap_gpdm.core", ["mocap_gpdm.io", "mocap_gpdm.kinematics", "mocap_gpdm.geometry"]),
     ("mocap_gpdm.kinematics", ["mocap_gpdm.io", "mocap_gpdm.observations"])],
)  # fmt: skip
def test_core_and_kinematics_load_without_the_layers_above(module, absent):
    """In a fresh interpreter: core imports no other layer, kinematics not io (no io ⇄ kinematics cycle)."""
    code = f"import sys, {module}; print([m for m in {absent!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout.strip() == "[]"
