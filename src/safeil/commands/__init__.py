"""The ``safeil`` subcommands: one module each (``register`` adds its parser, its handler runs it), named
with its summary line in ``_registry``; the modules whose names start with an underscore are shared
helpers. Each command is a thin layer over the library."""
