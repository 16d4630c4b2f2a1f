"""The collocation engine for two-point boundary value problems y' = F(y, P) on s in
[0, 1] with linear boundary conditions: ``solver.CollocationSolver`` (its ``solve``
returns a ``BVPSolution`` with ``success`` and ``message``), its schemes
(``collocation``), Newton (``newton``, ``abd``), meshes (``mesh``) and interpolants
(``hermite``).  It knows no optimal control: it imports only ``native`` and ``errors``."""
