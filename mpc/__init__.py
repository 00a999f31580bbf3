"""The MPC planner and the avoidability oracle (see the MPC issue); nothing here yet."""
