"""snake_study: the offline study of the wheeled snake suite (no ROS import).

The offline experiment (``snake-experiment``: the scenario, the closed loop, the metrics, the
writers and the figures), the report from a recorded bag (``snake-report``: a bag read back as
the same :class:`snake_study.record.RunRecord`), the manipulability maps' command and plots
(``snake-maps``) and the parameter sweeps on Dask (``snake-sweep``). It sits above the
simulator (``snake_sim``) and the controller (``snake_controller``), beside the start-up
package ``snake_bringup``; neither of the two imports the other.
"""
