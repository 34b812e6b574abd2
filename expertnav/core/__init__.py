"""The navigation-RL core: worlds -> sim -> env; agents, replay buffer, n-step targets, the training loop.

It knows nothing of the paper's method: a method plugs in a reward function, an extra batch source
and checkpoint metadata (:class:`expertnav.core.train.Plugins`). Importing this package imports
nothing else, so that the robot runtime can take ``expertnav.core.constants`` alone.
"""
