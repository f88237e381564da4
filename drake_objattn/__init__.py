"""Deep object-centric representations (Devin et al. 2018) in Drake."""

__version__ = "0.1.1"

# drake_objattn/Pour-v0 and drake_objattn/Sweep-v0 for gymnasium.make, once
# gymnasium is imported (the entry points are strings: nothing heavy is
# imported until make).
from drake_objattn.envs import register_with_gymnasium as _register_envs  # noqa: E402

_register_envs()
