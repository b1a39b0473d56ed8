"""The GNN's schedule handed to a second method: ``cpsat`` (``gnn+cpsat``), ``milp``
(``gnn+milp``) and ``ls`` (``gnn+ls``), one module per hand-off so each stays small."""
