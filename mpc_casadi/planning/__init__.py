"""The global layer over the MPC: a reference by progress along any path
(:mod:`.progress`), and replanning round walls and standing people (:mod:`.grid`,
:mod:`.replan`). Below the controller and above ``base``, so that the simulator and the
ROS node can both use it (docs/planning.md)."""
