"""The sim: MuJoCo plays the body on the bus (``node``), in the worlds of the tasks (``terrain``, ``tasks``);
the robot's MJCF and model helpers live in ``services.robot``."""
