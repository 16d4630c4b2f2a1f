"""Offline studies: the papers' comparisons and tables, parameter sweeps and their plots.
Nothing on the runtime path (the nodes, the service) imports them."""
