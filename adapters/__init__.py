"""Engine adapters: the Scene contract, the Result type and one Engine interface per engine.

Make engines with :func:`get_engine` (the one factory, :mod:`adapters.factory`); every engine's
``identity()`` and :func:`adapters.identity.cache_key` make every cache key.  The contract a plug-in
imports: :mod:`adapters.scene`, :mod:`adapters.result`, :mod:`adapters.errors`, :mod:`adapters.identity`,
:mod:`adapters.formats` (the Scene and Result files) and :mod:`adapters.files` (atomic, sealed files; it
imports nothing of dragbench, tests/test_architecture.py).
"""
from __future__ import annotations

from .errors import (EngineDiverged, EngineError, EngineTimeout, EngineUnavailable, SceneNotSupported,
                     UnrealizableOption)
from .factory import ENGINE_NAMES, get_engine
from .identity import EngineIdentity, cache_key
from .result import Result
from .scene import (ContactModel, Domain, Effect, Material, Particles, Plane, Recording, Role, Scene,
                    SceneError)

__all__ = ["ENGINE_NAMES", "get_engine", "EngineIdentity", "cache_key", "Scene", "SceneError", "Material",
           "ContactModel", "Domain", "Particles", "Plane", "Recording", "Role", "Effect", "Result", "EngineError",
           "EngineTimeout", "EngineDiverged", "EngineUnavailable", "UnrealizableOption", "SceneNotSupported"]
