# Which observer gain K_I detects the 10 N push at t = 1 s fastest without false alarms,
# over the measurement noise (report 2.7, figs. 17-19, where K_I = 10 was chosen by eye).
# Every K_I runs with the same 500 noise realisations (common random numbers); each
# threshold is evaluated on the same runs.
title: "Momentum observer: detection delay and false alarms against K_I over 500 noise seeds"
diagram: ../diagrams/collision.yaml
t_end: 2
grid:
  observer.K_I: [1, 2, 5, 10, 20, 50, 100]
seeds: 500
seed: 2026
metrics:
  - "detection:threshold=0.25,0.5,0.75,1,1.25,1.5,2,3,4"
