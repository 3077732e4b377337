"""The cloth: a projective-dynamics particle sheet on a table, grasped by the robot and the person."""
