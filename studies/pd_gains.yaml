# Which Kp and zeta give the best step response of the joint PD with Kd designed from zeta
# at the start configuration (report 2.2.3, eqs. 29-31)?
title: "Joint PD: overshoot, settling and peak torque over Kp and zeta"
diagram: ../diagrams/joint_pd_zeta.yaml
grid:
  pd.Kp: [5, 10, 18, 25, 40]
  pd.zeta: [0.3, 0.5, 0.7, 1, 2]
metrics: [overshoot, settling, peak_torque]
