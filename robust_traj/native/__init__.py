"""Compiling generated C with the machine's compiler and loading it (``codegen``), and
calling a compiled function over many points (``compiled_map``).  The bottom layer."""
