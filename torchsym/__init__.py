"""torchsym: a robot learns grounded relational symbols from a teacher by active learning."""

__version__ = "0.1.0"

__all__ = ["__version__"]
