"""Crane descriptions: every validation rule at its boundary, the defaults, and the error messages.

References: the stated rules of ``plant.description`` (docs/crane-file.md): lengths, masses, g,
full speed > 0; com, inertia, damping, servo tau >= 0; 0 <= com <= length; a cable has no mass,
centre or inertia; link 2 is massive with its centre off the pin; unknown keys are refused; errors
name the item (and the file). A uniform rod's inertia m l^2 / 12 is the textbook value.
"""
import math

import pytest

from plant.description import Crane, Link, crane_from_dict, load_crane, preset
from plant.description import PRESETS, preset_path

ROD = {"length_m": 0.5, "com_m": 0.25, "mass_kg": 2.0, "inertia_kgm2": 2.0 * 0.25 / 12}
CABLE = {"length_m": 1.0, "cable": True}


def rod_link(**kw):
    args = dict(length_m=0.5, com_m=0.25, mass_kg=2.0, inertia_kgm2=0.04, name="link1")
    args.update(kw)
    return Link(**args)


# ----------------------------------------------------------------------------- Link


@pytest.mark.parametrize("kw, msg", [
    ({"length_m": 0.0}, "link1.length_m must be positive, got 0.0"),
    ({"length_m": -0.1}, "link1.length_m must be positive"),
    ({"mass_kg": 0.0}, "link1.mass_kg must be positive, got 0.0"),
    ({"com_m": -1e-9}, "link1.com_m must not be negative"),
    ({"inertia_kgm2": -1e-9}, "link1.inertia_kgm2 must not be negative"),
    ({"damping_nms": -1e-9}, "link1.damping_nms must not be negative"),
    ({"com_m": 0.5 + 1e-9}, r"link1.com_m \(0.500000001\) must not exceed link1.length_m \(0.5\)"),
    ({"length_m": True}, "link1.length_m must be a number, got True"),
    ({"mass_kg": "1"}, "link1.mass_kg must be a number"),
    ({"mass_kg": math.inf}, "link1.mass_kg must be finite, got inf"),
    ({"com_m": math.nan}, "link1.com_m must be finite"),
])
def test_bad_link_values_name_the_field(kw, msg):
    with pytest.raises(ValueError, match=msg):
        rod_link(**kw)


def test_link_boundaries_are_accepted():
    # the closed ends of the ranges: centre at the upper pin or at the lower pin, zero inertia
    # (a point mass), zero damping; integers are numbers too
    assert rod_link(com_m=0.0).com_m == 0.0
    assert rod_link(com_m=0.5).com_m == 0.5
    assert rod_link(inertia_kgm2=0.0, damping_nms=0.0).is_point_mass
    assert rod_link(length_m=1, com_m=1, mass_kg=3).length_m == 1


def test_point_mass_is_a_massive_link_without_inertia():
    assert not rod_link().is_point_mass
    assert rod_link(inertia_kgm2=0.0).is_point_mass
    assert not Link.cable_link(1.0).is_point_mass      # a cable has zero inertia but is no mass


@pytest.mark.parametrize("key", ["com_m", "mass_kg", "inertia_kgm2"])
def test_cable_with_mass_centre_or_inertia_is_refused(key):
    with pytest.raises(ValueError, match=f"cable.{key} must be 0 for a massless cable link"):
        Link(1.0, cable=True, name="cable", **{key: 0.1})
    with pytest.raises(ValueError, match=f"cable.{key} must be a number"):
        Link(1.0, cable=True, name="cable", **{key: "0"})


def test_cable_still_checks_length_and_damping():
    with pytest.raises(ValueError, match="c.length_m must be positive"):
        Link(0.0, cable=True, name="c")
    with pytest.raises(ValueError, match="c.damping_nms must not be negative"):
        Link(1.0, cable=True, damping_nms=-1.0, name="c")
    c = Link.cable_link(2.5, name="rope")
    assert (c.length_m, c.cable, c.name, c.mass_kg, c.com_m, c.inertia_kgm2) == (2.5, True, "rope", 0.0, 0.0, 0.0)


def test_uniform_rod_is_centred_with_m_l2_over_12():
    r = Link.uniform_rod(0.6, 3.0, name="rod", damping_nms=0.01)
    assert (r.length_m, r.com_m, r.mass_kg, r.name, r.damping_nms) == (0.6, 0.3, 3.0, "rod", 0.01)
    assert r.inertia_kgm2 == pytest.approx(3.0 * 0.36 / 12, rel=1e-15)
    assert not r.cable


# ----------------------------------------------------------------------------- Crane


def crane(**kw):
    args = dict(link1=Link.cable_link(1.0), link2=rod_link(name="link2"))
    args.update(kw)
    return Crane(**args)


@pytest.mark.parametrize("kw, msg", [
    ({"trolley_mass_kg": 0.0}, "trolley.mass_kg must be positive"),
    ({"g_mps2": 0.0}, "g_mps2 must be positive"),
    ({"servo_tau_s": -1e-9}, "servo.tau_s must not be negative"),
    ({"full_speed_mps": 0.0}, "trolley.full_speed_mps must be positive"),
    ({"link2": Link.cable_link(1.0, name="link2")}, "link2 must be a massive link, not a cable"),
    ({"link2": rod_link(com_m=0.0, name="link2")}, "link2.com_m must be positive"),
])
def test_bad_crane_values_name_the_field(kw, msg):
    with pytest.raises(ValueError, match=msg):
        crane(**kw)


def test_crane_defaults_and_replace_validates_again():
    c = crane()
    assert (c.trolley_mass_kg, c.g_mps2, c.servo_tau_s, c.full_speed_mps, c.name) == (0.585, 9.81, 0.0, 1.0, "crane")
    assert crane(servo_tau_s=0.0).servo_tau_s == 0.0     # an ideal servo is allowed
    d = c.replace(g_mps2=1.62, name="moon")
    assert (d.g_mps2, d.name, d.link2) == (1.62, "moon", c.link2)
    assert c.g_mps2 == 9.81                               # a copy: the original is unchanged
    with pytest.raises(ValueError, match="g_mps2 must be positive"):
        c.replace(g_mps2=-9.81)


# ----------------------------------------------------------------------------- crane_from_dict


def test_dict_defaults_and_values():
    c = crane_from_dict({"link1": dict(CABLE), "link2": dict(ROD)})
    assert (c.trolley_mass_kg, c.g_mps2, c.servo_tau_s, c.full_speed_mps, c.name) == (0.585, 9.81, 0.0, 1.0, "crane")
    assert c.link1 == Link(1.0, cable=True, name="link1")
    assert c.link2 == Link(0.5, 0.25, 2.0, 2.0 * 0.25 / 12, name="link2")
    c = crane_from_dict({"name": "yard", "g_mps2": 9.8, "trolley": {"mass_kg": 7.0, "full_speed_mps": 0.3},
                         "servo": {"tau_s": 0.1}, "link1": dict(ROD, damping_nms=0.02), "link2": dict(ROD)},
                        name="ignored")
    assert (c.name, c.g_mps2, c.trolley_mass_kg, c.full_speed_mps, c.servo_tau_s) == ("yard", 9.8, 7.0, 0.3, 0.1)
    assert (c.link1.damping_nms, c.link1.cable, c.link1.name) == (0.02, False, "link1")
    assert crane_from_dict({"link1": dict(CABLE), "link2": dict(ROD)}, name="file-stem").name == "file-stem"


@pytest.mark.parametrize("data, msg", [
    ([("link1", CABLE)], "crane description must be a table"),
    ({"link1": CABLE, "link2": ROD, "link3": ROD, "colour": 1}, r"unknown key\(s\): colour, link3"),
    ({"link2": ROD}, r"needs a \[link1\] table"),
    ({"link1": CABLE}, r"needs a \[link2\] table"),
    ({"link1": CABLE, "link2": ROD, "trolley": 5}, r"\[trolley\] must be a table"),
    ({"link1": CABLE, "link2": ROD, "servo": [1]}, r"\[servo\] must be a table"),
    ({"link1": CABLE, "link2": ROD, "trolley": {"mass": 1, "speed": 2}}, r"\[trolley\] has unknown key\(s\): mass, speed"),
    ({"link1": CABLE, "link2": ROD, "servo": {"tau_s": 0.1, "gain": 2}}, r"\[servo\] has unknown key\(s\): gain"),
    ({"link1": CABLE, "link2": ROD, "trolley": {"tau_s": 0.1}}, r"\[trolley\] has unknown key\(s\): tau_s"),
    ({"link1": 1.0, "link2": ROD}, r"\[link1\] must be a table"),
    ({"link1": CABLE, "link2": dict(ROD, colour="red", size=1)}, r"\[link2\] has unknown key\(s\): colour, size"),
    ({"link1": dict(CABLE, cable="yes"), "link2": ROD}, "link1.cable must be true or false"),
    ({"link1": {"cable": True}, "link2": ROD}, r"\[link1\] needs length_m"),
    ({"link1": CABLE, "link2": {k: v for k, v in ROD.items() if k != "com_m"}}, r"\[link2\] needs com_m"),
    ({"link1": CABLE, "link2": {k: v for k, v in ROD.items() if k != "mass_kg"}}, r"\[link2\] needs mass_kg"),
    ({"link1": CABLE, "link2": {k: v for k, v in ROD.items() if k != "inertia_kgm2"}}, r"\[link2\] needs inertia_kgm2"),
    ({"link1": CABLE, "link2": ROD, "g_mps2": 0}, "g_mps2 must be positive"),
])
def test_bad_dicts_name_the_table_and_key(data, msg):
    with pytest.raises(ValueError, match=msg):
        crane_from_dict(data)


def test_cable_table_needs_only_its_length():
    assert crane_from_dict({"link1": {"length_m": 2.0, "cable": True}, "link2": ROD}).link1.length_m == 2.0
    # a massive link does not need damping (default 0) nor "cable" (default false)
    assert crane_from_dict({"link1": ROD, "link2": ROD}).link1.damping_nms == 0.0


# ----------------------------------------------------------------------------- files and presets


def test_load_crane_errors_name_the_file(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(ValueError, match=f"cannot read crane description {missing}: No such file"):
        load_crane(missing)
    bad = tmp_path / "bad.toml"
    bad.write_text("[link1\nlength_m = 1\n")
    with pytest.raises(ValueError, match=f"{bad}: not valid TOML"):
        load_crane(bad)
    bad.write_text("[link1]\nlength_m = 1.0\ncable = true\n")
    with pytest.raises(ValueError, match=rf"^{bad}: crane description needs a \[link2\] table$"):
        load_crane(bad)


def test_load_crane_takes_the_file_stem_as_name(tmp_path):
    p = tmp_path / "my_crane.toml"
    p.write_text("[link1]\nlength_m = 1.0\ncable = true\n[link2]\nlength_m = 0.5\ncom_m = 0.25\n"
                 "mass_kg = 2.0\ninertia_kgm2 = 0.04\n")
    assert load_crane(str(p)).name == "my_crane"


def test_presets_load_from_their_files():
    for name in PRESETS:
        assert preset(name) == load_crane(preset_path(name))
        assert preset_path(name).name == f"{name}.toml"
    assert preset("hydraulic").servo_tau_s == 0.05 and preset("hydraulic").trolley_mass_kg == 50.0
    with pytest.raises(ValueError, match="preset must be one of fmi, hydraulic, bay, got 'tower'"):
        preset_path("tower")


def test_paper_initial_conditions_keep_the_papers_senses():
    # paper, Figs. 7 and 8: 31.84 deg and 26.39 deg both clockwise (the same sense: first-mode-like,
    # in phase like chi1 > 0); 35.65 deg clockwise and 14.42 deg counter-clockwise (opposite senses:
    # second-mode-like, like chi2 < 0). Mirrored as a whole (module docstring), signs relative kept.
    from plant import linear_modes
    from plant.description import FIG7_THETA_DEG, FIG8_THETA_DEG
    chi1, chi2 = linear_modes(preset("fmi")).mode_ratios
    assert FIG7_THETA_DEG == (31.84, 26.39) and FIG7_THETA_DEG[1] / FIG7_THETA_DEG[0] * chi1 > 0
    assert tuple(abs(v) for v in FIG8_THETA_DEG) == (35.65, 14.42)
    assert FIG8_THETA_DEG[0] > 0 and FIG8_THETA_DEG[1] / FIG8_THETA_DEG[0] * chi2 > 0
