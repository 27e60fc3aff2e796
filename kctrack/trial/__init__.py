"""Whole recordings: a Pose2Sim trial folder to poses and the files other tools read."""
