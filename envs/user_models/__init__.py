"""Project simulated users, one module per user (``wcrl.envs.user_models``).

Each module defines a :class:`wcrl.envs.users.SimulatedUser` subclass and registers it
(``@register_user("<name>")``); its settings are ``conf/user/<name>.yaml``. The registry imports every
module here on first use (:func:`wcrl.envs.users.discover`), so a new user is this one file and its
YAML: docs/extending.md has a worked example. The thesis's users are in ``envs/users.py`` (Algorithms
4-6) and ``envs/head_user.py`` (the head-control user).
"""
