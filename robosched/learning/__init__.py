"""Learned schedulers.

Temporal problems: RoboGNN (graph attention over the STN, trained by imitation of CP-SAT):
``graphs`` (state and exact action mask), ``model`` (the network), ``rollout`` (the
policy's search: greedy, with bounded backtracking on dead ends), ``experts`` and
``train`` (imitation), ``policy`` (method ``gnn``), ``pipeline`` (method ``gnn+cpsat``), ``command`` (``robosched train temporal``). The shipped checkpoint
is ``checkpoints/temporal_gnn.pt``.

Coalition problems: DBGM, in :mod:`robosched.learning.coalition`. Transport problems: a
Gymnasium environment on the rule dispatcher's core and a DQN (methods ``dqn``,
``dqn+cpsat``; ``robosched train transport``), in :mod:`robosched.learning.transport`.
"""
