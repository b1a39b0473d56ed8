"""The GNN's schedule handed to a second method: ``cpsat`` (``gnn+cpsat``), ``milp``
(``gnn+milp``) and ``ls`` (``gnn+ls``), one module per hand-off so each stays small; and
the learned dispatcher's schedule and regrets handed to the neighbourhood search: ``lns``
(``dispatch+lns``) with its chooser in ``steer``."""
