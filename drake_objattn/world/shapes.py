"""The procedural objects of the world, one import away: mugs, cups, the
bottle and almonds, fruit, dustpan and sweeper, clutter.

Each family lives in its own module under :mod:`drake_objattn.world.families`
(``vessels``, ``bottle``, ``fruit``, ``tools``, ``clutter``; shared parts in
``base``); textures in :mod:`drake_objattn.world.textures`, meshes
(``trimesh.Trimesh``) in :mod:`drake_objattn.world.mesh` and
:mod:`drake_objattn.world.profiles` / :mod:`drake_objattn.world.primitives`.
This module re-exports their public
names.  All randomness comes from an explicit ``numpy.random.Generator``;
functions that take an optional ``rng`` default to a fixed seed.
"""

from drake_objattn.world.families.base import (
    FAMILIES,
    BoxPrimitive,
    CylinderPrimitive,
    Primitive,
    ProceduralObject,
    SpherePrimitive,
    scale_object,
)
from drake_objattn.world.families.bottle import (
    BottleParams,
    make_almond,
    make_bottle,
    mouth_position,
)
from drake_objattn.world.families.clutter import CLUTTER_KINDS, NAMED_CLUTTER_KINDS, make_clutter
from drake_objattn.world.families.fruit import FRUIT_KINDS, make_fruit
from drake_objattn.world.families.tools import make_dustpan, make_sweeper
from drake_objattn.world.families.vessels import (
    CUP_PRESETS,
    HANDLE_KINDS,
    MUG_PRESETS,
    MugParams,
    make_cup,
    make_mug,
)
from drake_objattn.world.textures import TEXTURE_KINDS, make_pattern_texture

__all__ = [
    "FAMILIES",
    "BoxPrimitive",
    "CylinderPrimitive",
    "SpherePrimitive",
    "Primitive",
    "ProceduralObject",
    "scale_object",
    "TEXTURE_KINDS",
    "make_pattern_texture",
    "HANDLE_KINDS",
    "MugParams",
    "MUG_PRESETS",
    "CUP_PRESETS",
    "make_mug",
    "make_cup",
    "BottleParams",
    "make_bottle",
    "mouth_position",
    "make_almond",
    "FRUIT_KINDS",
    "make_fruit",
    "make_dustpan",
    "make_sweeper",
    "CLUTTER_KINDS",
    "NAMED_CLUTTER_KINDS",
    "make_clutter",
]
