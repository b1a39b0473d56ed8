"""DBGM: the learned coalition scheduler (graph attention + bipartite matching, imitation).

``state`` (features and masks of a decision time), ``network`` (2-layer GAT over the
task DAG, robot/subteam embedding, Q-network), ``rollout`` (the policy inside the
coalition heuristics' event core, with greedy or optimal matching), ``experts`` (CP-SAT
demonstrations, cached through :mod:`robosched.learning.expert_cache`), ``train``
(Eqs. 15-16), ``dagger`` (CP-SAT labels of the policy's own states), ``policy`` (method
``dbgm``), ``pipelines`` (method ``dbgm+cpsat``), ``adapt`` (re-planning after a failure). The shipped checkpoint is ``checkpoints/dbgm-coalition.pt``.
"""
