"""Effects registered by name; importing this package registers the built-in library."""

from pipeline.physics.effects import library as _library  # noqa: F401
from pipeline.physics.effects.base import (
    CATEGORIES,
    Effect,
    EffectError,
    LoadCase,
    Param,
    ParamSetting,
    get_effect,
    register,
    registered_effects,
)

__all__ = [
    "CATEGORIES",
    "Effect",
    "EffectError",
    "LoadCase",
    "Param",
    "ParamSetting",
    "get_effect",
    "register",
    "registered_effects",
]
