# expect: exit 2 robot.exit_points_W: expected at least 1 cable, got 0
# nothing but a comment
