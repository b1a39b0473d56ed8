"""Learned schedulers, one subpackage per problem kind, with the same roles in each.

Each of :mod:`~robosched.learning.temporal` (RoboGNN), :mod:`~robosched.learning.coalition`
(DBGM) and :mod:`~robosched.learning.transport` (DQN) names its modules by role where the
role exists: ``state`` (features, graphs or observation), ``network``, ``rollout``,
``policy`` (the method's ``solve``), ``experts``, ``train``, ``dagger`` and ``pipelines``
(the hand-offs to an exact solver), plus a few extras of its own.

Why the shared modules sit here: every kind trains, checkpoints and hands off the same
way. :mod:`~robosched.learning.imitation` holds the imitation and DAgger loops,
:mod:`~robosched.learning.checkpoint_io` the checkpoint files and their checks,
:mod:`~robosched.learning.expert_cache` the cached CP-SAT demonstrations,
:mod:`~robosched.learning.settings` the size bounds and loop settings,
:mod:`~robosched.learning.training_curve` the curve PNG and
:mod:`~robosched.learning.handoff` the policy-then-solver result. The shipped checkpoints
are in the ``checkpoints/`` folder beside them.
"""
