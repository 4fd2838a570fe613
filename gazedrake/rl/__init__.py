"""Gaze as a Gymnasium environment: one step is one decision of the gaze
arbiter (``rl.environment``). Importing the package registers it with
Gymnasium, so ``import gazedrake.rl`` then ``gymnasium.make(ENV_ID)``, or
``gymnasium.make("gazedrake.rl:gazedrake/GazeAllocation-v0")`` alone.
``rl.training`` trains a gaze policy in it with MaskablePPO (the ``rl``
extra) and saves it for numpy inference (``decision.learnt_policy``)."""

from gazedrake.rl.environment import ENV_ID, GazeAllocationEnv

__all__ = ["ENV_ID", "GazeAllocationEnv"]
