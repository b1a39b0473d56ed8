"""RoboGNN: the learned temporal scheduler (graph attention over the STN, imitation of CP-SAT).

``state`` (the schedule state, its graph and exact action mask), ``network`` (the
network), ``kernels`` (the rollout's compiled hot path), ``rollout`` (greedy, with
bounded backtracking on dead ends), ``experts`` and ``train`` (imitation), ``dagger``
(CP-SAT labels of the policy's own states), ``distill`` (the narrower ``fast`` network),
``policy`` (method ``gnn``) and ``pipelines`` (methods ``gnn+cpsat``, ``gnn+milp``,
``gnn+ls``). The shipped checkpoint is ``checkpoints/temporal_gnn.pt``.
"""
