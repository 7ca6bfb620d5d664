"""mpc_casadi: tracking MPC with obstacle avoidance for differential-drive wheelchairs."""

__version__ = "0.1.0"
