"""Shared by the experiments' tests: one local Ray instance (``ray_support.needs_ray``)."""

import pytest


@pytest.fixture(scope="module")
def ray_instance():
    """One local Ray instance with 2 CPUs for a module's Ray tests."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()
