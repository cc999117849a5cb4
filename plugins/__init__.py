"""navkit's built-in plugins, installed as the ``navkit_builtins`` package.

Each module registers its components through the ``navkit`` entry-point group, exactly
as a third-party plugin does; nothing about them is special-cased.
"""
