"""snake_bringup: the start-up of the wheeled snake suite.

The suite's launcher (``snake-bringup``, and ``snake-composed``: every node in one process),
the plan and checks behind ``ros2 launch snake_bringup snake.launch.py``, the goal tool
(``snake-goal``), the real-time mode (``snake-realtime``) and the shipped config and launch
files. It sits above the simulator (``snake_sim``) and the controller (``snake_controller``),
which do not import it; the offline study is the package ``snake_study``.
"""
