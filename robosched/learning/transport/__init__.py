"""Learned transport scheduler: deep Q-learning on a Gymnasium environment of the robot cell.

One simulator: the environment steps the rule dispatcher's own core
(:class:`robosched.heuristics.transport_dispatch.Dispatcher`: ``start``, ``legal_hops``,
``apply``, ``wait``, ``done``, ``outcome``), so FIFO, the priority rules and the DQN differ only in
which legal hop they pick. Modules: ``actions`` (the paper's 2n+1 actions over the
dispatcher's hops), ``state`` (the normalised global observation), ``env``
(:class:`~robosched.learning.transport.env.TransportEnv`, Gymnasium id
``robosched/Transport-v0``), ``network`` (the Q-network and its checkpoint), ``train``
(imitation of a pilot expert with value regression, DAgger, then Double DQN), ``policy`` (method ``dqn``),
``pipelines`` (method ``dqn+cpsat``).

The size-agnostic policy (method ``hopnet``), on the same core with nothing padded:
``hop_features`` (one relative feature row per legal hop), ``hop_network`` (shared-weight
attention over the hops, and its checkpoint), ``hop_rollout`` (greedy, sampled and rule
rollouts through the dispatcher's decision points), ``hop_env``
(:class:`~robosched.learning.transport.hop_env.HopEnv`, Gymnasium id
``robosched/TransportHops-v0``: a graph observation of the hops, actions over them with a
mask), ``hop_train`` (imitation of the best rule or CP-SAT schedule, then
self-labelling; CP-SAT's demonstrations in ``hop_experts``), ``hop_policy`` (method
``hopnet``), ``hop_pipelines`` (method ``hopnet+cpsat``).

Importing this package registers the Gymnasium id, so from anywhere::

    gymnasium.make("robosched.learning.transport:robosched/Transport-v0", preset="ifac-random")
    gymnasium.make(ENV_ID, problem=my_problem)  # after importing robosched.learning.transport
"""

ENV_ID = "robosched/Transport-v0"
HOP_ENV_ID = "robosched/TransportHops-v0"


def register_env() -> None:
    """Register :data:`ENV_ID` and :data:`HOP_ENV_ID` with Gymnasium (idempotent)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="robosched.learning.transport.env:TransportEnv")
    if HOP_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=HOP_ENV_ID, entry_point="robosched.learning.transport.hop_env:HopEnv")


register_env()
