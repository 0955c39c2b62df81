"""Pure functions and config schemas: the robot, kinematics, features and
interaction matrix, Π, the TCA law, the TDA, the workspace, the scenario.
No LeafSystem here; imports only cdpr_drake.common."""
