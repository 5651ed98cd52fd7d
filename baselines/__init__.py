"""Reference policies over the per-carrier observation of ``xsycon_v0``.

``GreedyPolicy`` is the hand-coded X-SYCON controller (SPEC section 7) acting on the
observation alone; ``RandomPolicy`` picks actions uniformly. Both take a batch of
observations (any number of carriers, from one env or many) and return int64 actions.
"""

from baselines.policies import GreedyPolicy, RandomPolicy, make_policy

__all__ = ["GreedyPolicy", "RandomPolicy", "make_policy"]
