"""ROS 2 on the supervisor's side (docs/ros2.md): the live mirror of a run's steps
(``mirror``), the messages of one step (``content``), the ROS 2 bag of a run directory
(``bag``), and the flags of ``covtrack run`` and ``supervisor`` with the ``export`` verb
(``cli``)."""
