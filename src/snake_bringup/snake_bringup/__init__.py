"""snake_bringup: the application layer of the wheeled snake suite.

The offline experiment (``snake-experiment``), the report from a bag (``snake-report``), the
figures, the suite's launcher (``snake-bringup``), the goal tool (``snake-goal``) and the
manipulability maps' command and plots (``snake-maps``). It sits above the simulator
(``snake_sim``) and the controller (``snake_controller``), which do not import it.
"""
