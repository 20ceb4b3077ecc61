"""Engine adapters: the Scene contract, the Result type and one Engine interface per engine."""
from __future__ import annotations

from .errors import EngineError, EngineUnavailable, SceneNotSupported, UnrealizableOption
from .result import Result
from .scene import (ContactModel, Domain, Effect, Material, Particles, Plane, Recording, Role, Scene,
                    SceneError)

ENGINE_NAMES = ("reference", "yade", "liggghts")

__all__ = ["ENGINE_NAMES", "get_engine", "Scene", "SceneError", "Material", "ContactModel", "Domain",
           "Particles", "Plane", "Recording", "Role", "Effect", "Result", "EngineError", "EngineUnavailable",
           "UnrealizableOption", "SceneNotSupported"]


def get_engine(name: str, **options):
    """The Engine for ``name`` (reference, yade, liggghts) configured with ``options``."""
    if name == "reference":
        from .reference import ReferenceEngine
        return ReferenceEngine(**options)
    if name == "yade":
        from .yade import YadeEngine
        return YadeEngine(**options)
    if name == "liggghts":
        from .liggghts import LiggghtsEngine
        return LiggghtsEngine(**options)
    raise ValueError(f"engine = {name!r}: allowed: {', '.join(ENGINE_NAMES)}")
