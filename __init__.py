# Blender loads the extension from here; everything lives in addon/ and core/.
# Guarded: pytest imports this file on its own (the repository root is a package for it),
# where a relative import has no parent package.
if __package__:
    from .addon import register, unregister  # noqa: F401
