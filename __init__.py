# Blender loads the extension from here; everything lives in addon/ and core/.
from .addon import register, unregister  # noqa: F401
