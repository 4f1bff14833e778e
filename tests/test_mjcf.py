"""Sanity checks of every MJCF file in mjcf/ (in the manner of mujoco_menagerie's model test)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest_helpers import REPO

MJCF_DIR = REPO / "mjcf"
MJCF_FILES = sorted(MJCF_DIR.glob("*.xml"))
ROBOT = MJCF_DIR / "flexible_joint_robot.xml"

#: Element types that must all carry a name (conventions.md: no joint, actuator or sensor
#: without a name).
NAMED_TYPES = {
    "joint": (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
    "actuator": (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
    "sensor": (mujoco.mjtObj.mjOBJ_SENSOR, "nsensor"),
    "tendon": (mujoco.mjtObj.mjOBJ_TENDON, "ntendon"),
    "body": (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
}


def _ids(files):
    return [f.name for f in files]


def test_mjcf_folder_has_the_robot_and_the_scene():
    assert {f.name for f in MJCF_FILES} >= {"flexible_joint_robot.xml", "scene.xml"}


@pytest.mark.parametrize("path", MJCF_FILES, ids=_ids(MJCF_FILES))
def test_compiles(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nq == 2 and model.nv == 2 and model.nu == 1


@pytest.mark.parametrize("path", MJCF_FILES, ids=_ids(MJCF_FILES))
def test_random_control_raises_no_warning(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(20240601)
    # 3000 steps of 1 ms with ctrl uniform in [-12, 12] V: well beyond the inputs of any
    # scenario (<= ~2 V), so the link swings over the top; still no warning is allowed.
    for _ in range(3000):
        data.ctrl[:] = rng.uniform(-12.0, 12.0, size=model.nu)
        mujoco.mj_step(model, data)
    counts = {mujoco.mjtWarning(i).name: w.number for i, w in enumerate(data.warning)}
    assert all(n == 0 for n in counts.values()), counts
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


@pytest.mark.parametrize("path", MJCF_FILES, ids=_ids(MJCF_FILES))
@pytest.mark.parametrize("kind", sorted(NAMED_TYPES))
def test_every_element_has_a_name(path, kind):
    model = mujoco.MjModel.from_xml_path(str(path))
    obj, count_attr = NAMED_TYPES[kind]
    unnamed = [i for i in range(getattr(model, count_attr)) if not mujoco.mj_id2name(model, obj, i)]
    assert not unnamed, f"unnamed {kind}(s) with ids {unnamed}"


def test_robot_has_the_named_elements_the_testbed_reads():
    model = mujoco.MjModel.from_xml_path(str(ROBOT))
    for obj, names in [
        (mujoco.mjtObj.mjOBJ_JOINT, ["motor", "link"]),
        (mujoco.mjtObj.mjOBJ_TENDON, ["spring"]),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, ["motor"]),
        (mujoco.mjtObj.mjOBJ_SENSOR, ["motor_angle", "link_angle", "motor_velocity",
                                      "link_velocity", "spring_deflection"]),
        (mujoco.mjtObj.mjOBJ_KEY, ["home"]),
    ]:
        for name in names:
            assert mujoco.mj_name2id(model, obj, name) >= 0, (obj, name)


def test_robot_options():
    model = mujoco.MjModel.from_xml_path(str(ROBOT))
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.timestep == 1e-3
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not model.actuator_ctrllimited[model.actuator("motor").id]


@pytest.mark.parametrize("path", MJCF_FILES, ids=_ids(MJCF_FILES))
def test_home_keyframe_is_an_equilibrium(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    # Hanging down, spring relaxed, no input: every force is exactly zero (sin(0) = 0,
    # k * 0 = 0), so the accelerations are zero to rounding.
    np.testing.assert_allclose(data.qacc, 0.0, atol=1e-12)


#: Files that are plants only: they hold effects the T-S model does not have, on purpose.
PLANT_ONLY = {"flexible_joint_robot_worn.xml": "friction loss is not in the T-S model"}
MODEL_FILES = [p for p in MJCF_FILES if p.name not in PLANT_ONLY]


@pytest.mark.parametrize("path", MODEL_FILES, ids=_ids(MODEL_FILES))
def test_passes_the_form_check_of_the_observer_s_model(path):
    # Every shipped file but the plant-only ones may serve as the observer's model.
    from testbed.robot.parameters import check_model_form

    check_model_form(mujoco.MjModel.from_xml_path(str(path)), source=path.name)


@pytest.mark.parametrize("name", sorted(PLANT_ONLY))
def test_a_plant_only_file_is_refused_as_the_observer_s_model(name):
    from testbed.errors import PlantModelError
    from testbed.robot.parameters import check_model_form

    with pytest.raises(PlantModelError, match=PLANT_ONLY[name]):
        check_model_form(mujoco.MjModel.from_xml_path(str(MJCF_DIR / name)), source=name)
