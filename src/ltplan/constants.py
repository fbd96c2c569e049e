"""Physical constants shared by the models, the planner and the reports."""

#: Gravitational acceleration [m/s^2].
G = 9.81
