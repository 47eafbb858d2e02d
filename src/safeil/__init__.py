"""safeil: safe imitation learning with a prescribed safety constraint (LGAIL)."""

__version__ = "0.1.0"
