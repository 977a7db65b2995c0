"""kinematics' records are keyword-only frozen dataclasses."""

import dataclasses

import pytest

from kinematics.build import BuildConfig, BuildResult, Operation
from kinematics.execution import ExecutionRecord, NoiseModel
from kinematics.planning import CostWeights, GraspResult, MotionPlan, PlaceResult, PlannerConfig
from kinematics.urdf import CollisionPrimitive
from kinematics.validate import Collision, Validation

RECORDS = [
    BuildConfig,
    BuildResult,
    Collision,
    CollisionPrimitive,
    CostWeights,
    ExecutionRecord,
    GraspResult,
    MotionPlan,
    NoiseModel,
    Operation,
    PlaceResult,
    PlannerConfig,
    Validation,
]


@pytest.mark.parametrize("record", RECORDS, ids=[r.__name__ for r in RECORDS])
def test_record_is_keyword_only_and_frozen(record):
    assert record.__dataclass_params__.frozen
    assert all(f.kw_only for f in dataclasses.fields(record))


def test_configs_refuse_positional_arguments_and_assignment():
    with pytest.raises(TypeError):
        NoiseModel(0.0)  # type: ignore[misc]
    cfg = PlannerConfig(seeds=4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.seeds = 8  # type: ignore[misc]
    assert dataclasses.replace(cfg, seeds=8).seeds == 8
    assert NoiseModel.none() == NoiseModel(
        place_sigma_xy=0.0,
        place_sigma_yaw=0.0,
        grasp_failure=0.0,
        sense_sigma_position=0.0,
        sense_sigma_rotation=0.0,
    )
