"""neuroadaptive: multirate neural-adaptive control with hashed CMAC networks."""

from neuroadaptive._core import __version__

__all__ = ["__version__"]
