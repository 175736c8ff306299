"""The robot's model: stiffness modes, geometry, self-collision, wheels, the spiral fits,
kinematics (CasADi) and thermal physics. No solvers, no time loop."""
