# MuJoCo tasks, one folder per task, and the environment interface.
