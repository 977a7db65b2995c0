"""Adapters to other active-learning libraries (optional extras): BoTorch, scikit-activeml.

Each adapter lives in its own module and imports its host library there only, so that
``import torchsym`` never needs the extras.
"""

__all__: list[str] = []
