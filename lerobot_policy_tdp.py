import lerobot_tdp  # noqa: F401  LeRobot imports the distribution lerobot_policy_tdp by its own name
