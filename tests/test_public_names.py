"""What a user imports stands at the packages' top; the path README once showed still
imports, with a deprecation warning."""

import importlib
import sys

import pytest


def test_the_detector_environments_and_policies_import_from_the_top():
    import dfsu
    import kitchen_sim
    from dfsu.core.detector import Detector
    from kitchen_sim.envs import KitchenActEnv
    from kitchen_sim.skills import DetectionSkillPolicy

    assert dfsu.Detector is Detector and kitchen_sim.KitchenActEnv is KitchenActEnv
    assert kitchen_sim.DetectionSkillPolicy is DetectionSkillPolicy
    assert all(getattr(kitchen_sim, name) for name in kitchen_sim.__all__)
    with pytest.raises(AttributeError, match="no attribute 'Nothing'"):
        kitchen_sim.Nothing  # noqa: B018


def test_the_old_detector_path_imports_with_a_deprecation_warning():
    from dfsu.core.detector import Detector

    sys.modules.pop("dfsu.detector", None)
    with pytest.warns(DeprecationWarning, match="from dfsu import Detector"):
        old = importlib.import_module("dfsu.detector")
    assert old.Detector is Detector
