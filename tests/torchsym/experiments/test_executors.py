"""The executors against the executor contract (torchsym.testing.units), and worker deaths."""

import subprocess
import sys

import pytest

from tests.torchsym.experiments.ray_support import HAS_RAY, needs_ray
from torchsym.errors import InputDataError
from torchsym.experiments.executors import LocalExecutor, RayExecutor, make_executor
from torchsym.experiments.units import Unit
from torchsym.testing.units import ExecutorTestCase, attempts, flaky_unit


class TestInProcess(ExecutorTestCase):
    def make_executor(self):
        return LocalExecutor()


class TestInProcessWithMoreRetries(ExecutorTestCase):
    retries = 2

    def make_executor(self):
        return LocalExecutor(retries=2)


class TestProcessPool(ExecutorTestCase):
    def make_executor(self):
        return LocalExecutor(workers=2)


def test_a_pool_worker_killed_mid_unit_is_replaced_and_its_unit_run_again(tmp_path):
    marker = tmp_path / "m"
    units = [Unit(key="dies", params={"x": 6, "marker": str(marker), "times": 1, "how": "die"})]
    units += [Unit(key=f"ok{i}", params={"x": i, "marker": str(tmp_path / f"o{i}"),
                                         "times": 0, "how": "die"}) for i in range(3)]  # fmt: skip
    out = {o.key: o for o in LocalExecutor(workers=2).run(flaky_unit, units)}
    assert out["dies"].ok and out["dies"].payload == {"value": 36}
    # started twice, or three times if it first died beside another unit (not charged then)
    assert attempts(marker) == out["dies"].attempts in (2, 3)
    assert all(out[f"ok{i}"].payload == {"value": i * i} for i in range(3))


def test_a_unit_whose_worker_keeps_dying_is_reported(tmp_path):
    units = [Unit(key="dies", params={"x": 1, "marker": str(tmp_path / "m"), "times": 5,
                                      "how": "die"})]  # fmt: skip
    (out,) = LocalExecutor(workers=2).run(flaky_unit, units)
    assert not out.ok and "worker died" in out.error and attempts(tmp_path / "m") == 2


def test_a_unit_that_kills_its_pool_is_found_and_the_others_are_not_charged(tmp_path):
    def unit(key, x, times):
        params = {"x": x, "marker": str(tmp_path / key), "times": times, "how": "die"}
        return Unit(key=key, params=params)

    units = [unit("ok0", 0, 0), unit("dies", 9, 99), unit("ok1", 1, 0), unit("ok2", 2, 0)]
    started = []
    out = {o.key: o for o in LocalExecutor(workers=2).run(flaky_unit, units, started.append)}
    assert not out["dies"].ok and "worker died" in out["dies"].error
    # twice charged, alone; once more uncharged if the pool broke while another unit ran in it
    assert attempts(tmp_path / "dies") == out["dies"].attempts in (2, 3)
    for i in range(3):  # started again if the pool broke under them, never charged a try
        assert out[f"ok{i}"].payload == {"value": i * i} and out[f"ok{i}"].attempts in (1, 2)
    assert sorted(started) == sorted(u.key for u in units)  # each reported started once


def test_make_executor_refuses_options_of_the_other_executor():
    with pytest.raises(InputDataError, match="--address is for --executor ray"):
        make_executor("local", address="auto")
    with pytest.raises(InputDataError, match="unknown executor 'slurm'"):
        make_executor("slurm")  # type: ignore[arg-type]
    with pytest.raises(InputDataError, match="workers must be >= 1"):
        LocalExecutor(workers=0)
    if HAS_RAY:
        with pytest.raises(InputDataError, match="--workers is for --executor local"):
            make_executor("ray", workers=2)


@needs_ray
@pytest.mark.usefixtures("ray_instance")
class TestRay(ExecutorTestCase):
    retries = 2

    def make_executor(self):
        return RayExecutor(max_retries=2)


@needs_ray
@pytest.mark.usefixtures("ray_instance")
def test_a_ray_worker_killed_mid_unit_is_retried_by_ray(tmp_path):
    marker = tmp_path / "m"
    units = [Unit(key="dies", params={"x": 7, "marker": str(marker), "times": 1, "how": "die"})]
    (out,) = RayExecutor(max_retries=1).run(flaky_unit, units)
    assert out.ok and out.payload == {"value": 49} and attempts(marker) == 2
    pids = marker.read_text().split()
    assert pids[0] != pids[1]  # the second try ran in another worker process


def test_ray_is_imported_only_when_its_executor_is_made():
    code = (
        "import sys, torchsym.experiments, torchsym.cli; "
        "from torchsym.experiments import make_executor; make_executor('local'); "
        "assert 'ray' not in sys.modules, 'ray was imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
