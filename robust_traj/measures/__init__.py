"""Measures of a move, the yardstick every other part uses: the one per-move sway
accumulator (``sway``: transient peak and RMS, residual peak, settling, gaps) and the
reference metrics (``metrics``).  Depends on nothing else in the package."""
