"""Shared fixtures for the plant tests."""
import pytest

from plant import preset


@pytest.fixture(scope="session")
def fmi():
    return preset("fmi")


@pytest.fixture(scope="session")
def hydraulic():
    return preset("hydraulic")


#: The Table 1 crane written as bodies and joints (the general multibody description).
TABLE1_BODIES = """
angles = [["body", "l1"], ["body", "l2"]]
[[body]]
name = "trolley"
mass_kg = 0.585
inertia_kgm2 = 0.01
[[body]]
name = "l1"
mass_kg = 0.09912
inertia_kgm2 = 2.26875e-4
y_m = -0.0825
phi_deg = -90
[[body]]
name = "l2"
mass_kg = 0.07434
inertia_kgm2 = 1.21422e-4
y_m = -0.235
phi_deg = -90
[[joint]]
name = "guide"
kind = "translational"
body_i = "trolley"
[[joint]]
name = "drive"
kind = "driver"
body_i = "trolley"
[[joint]]
name = "A"
kind = "revolute"
body_i = "trolley"
body_j = "l1"
point_j = [-0.0825, 0.0]
[[joint]]
name = "B"
kind = "revolute"
body_i = "l1"
body_j = "l2"
point_i = [0.0825, 0.0]
point_j = [-0.07, 0.0]
"""


@pytest.fixture(scope="session")
def table1_bodies_toml():
    """The Table 1 crane as a general bodies-and-joints description (TOML text)."""
    return TABLE1_BODIES


# ------------------------------------------------------------------ synthetic videos (issue 18)
# Rendered once per session: the unshaped trapezoid of the Table 1 crane at 60 and 30 fps.

@pytest.fixture(scope="session")
def unshaped_video_60(tmp_path_factory, fmi):
    from video_render import render_unshaped
    return render_unshaped(tmp_path_factory.mktemp("video60") / "unshaped60.mp4", fmi, 60.0)


@pytest.fixture(scope="session")
def unshaped_video_30(tmp_path_factory, fmi):
    from video_render import render_unshaped
    return render_unshaped(tmp_path_factory.mktemp("video30") / "unshaped30.mp4", fmi, 30.0, seed=1)
