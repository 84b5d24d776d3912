"""synthesis stage.

``from pneucascade.synthesis import hinfsyn``: H-infinity synthesis with LMI pole regions,
shaped like ``control.hinfsyn`` (synthesis/regional.py). Imported lazily, so that importing
another synthesis module does not load cvxpy.
"""

from typing import Any

__all__ = ["hinfsyn"]


def __getattr__(name: str) -> Any:
    if name == "hinfsyn":
        from .regional import hinfsyn

        return hinfsyn
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
