"""Loop shells that lift the scalar physics of ``*_math.py`` to whole particle sets."""
