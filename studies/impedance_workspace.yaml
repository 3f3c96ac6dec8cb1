# Where in the workspace does the tuned Cartesian impedance (K 14, D 13, eq. 32) bring the
# TCP to its target, and how close to a singularity (m_kin) does the arm pass on the way?
# Targets on a 5 x 5 grid of the plane, 0.4 m apart; the arm's reach is 1 m, so the four
# corners (1.13 m from the base) cannot be reached.
title: "Cartesian impedance over the workspace: reached, final error, min m_kin, peak torque"
diagram: ../diagrams/cartesian_impedance.yaml
variant: tuned
grid:
  impedance.x_des: [[-0.8, -0.8], [-0.4, -0.8], [0.0, -0.8], [0.4, -0.8], [0.8, -0.8],
                    [-0.8, -0.4], [-0.4, -0.4], [0.0, -0.4], [0.4, -0.4], [0.8, -0.4],
                    [-0.8, 0.0], [-0.4, 0.0], [0.0, 0.0], [0.4, 0.0], [0.8, 0.0],
                    [-0.8, 0.4], [-0.4, 0.4], [0.0, 0.4], [0.4, 0.4], [0.8, 0.4],
                    [-0.8, 0.8], [-0.4, 0.8], [0.0, 0.8], [0.4, 0.8], [0.8, 0.8]]
metrics: ["reached:tol=0.001,0.01", final_error, min_m_kin, peak_torque, "overshoot",
          "settling:band=0.05"]
